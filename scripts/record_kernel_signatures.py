"""Record the argument types each kernel is compiled for by the planning commands.

Run: python scripts/record_kernel_signatures.py   (after changing a kernel's arguments or a wrapper's dtypes)

Runs ``skyroute warm``'s pipeline (:func:`skyroute.cli.warm.warm_kernels`, the same calls as
``demo``, ``plan``, ``build``, ``batch`` and ``serve``) in a new process with an empty kernel
cache, and writes every skyroute kernel compiled there, its signatures and the order they were
first compiled in to ``src/skyroute/kernel_signatures.json`` (package data). A first run's
background process compiles the later-stage kernels from that file
(:class:`skyroute.kernel_cache.BackgroundCompile`); ``tests/unit/test_kernel_signatures.py``
fails when the file no longer matches what the pipeline compiles.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src" / "skyroute" / "kernel_signatures.json"

CHILD = r"""
import json, sys
from skyroute.cli.warm import warm_kernels
from skyroute.kernel_cache import compile_listener, excess_signatures, signature_record

order = []
with compile_listener(lambda e: e.started and e.kernel not in order and order.append(e.kernel)):
    warm_kernels()
for name, sigs in excess_signatures().items():
    print(f"{name}: {len(sigs)} signatures", *sigs, sep="\n    ", file=sys.stderr)
json.dump(signature_record(order), sys.stdout)
"""


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="skyroute-record-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        run = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True)
    if run.stderr.strip():
        print(run.stderr, file=sys.stderr)
    if run.returncode:
        sys.exit(run.returncode)
    out = run.stdout
    record = json.loads(out)
    OUT.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {OUT}: {len(record['kernels'])} kernels")


if __name__ == "__main__":
    main()
