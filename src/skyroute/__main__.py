"""``python -m skyroute`` runs the command line."""

import sys

from skyroute.cli import main

sys.exit(main())
