"""A throw-away PostgreSQL cluster for tests and benchmarks: ``initdb`` + ``postgres`` on loopback.

The server binaries are looked up in ``$SKYROUTE_PG_BIN``, ``/usr/lib/postgresql/*/bin`` and
PATH; without them :func:`pg_bin` skips the test with the reason. As root, the cluster runs as
the ``postgres`` user, in a data folder it owns: ``initdb`` through ``runuser``, the server
started with that user's ids directly (``runuser`` would stand between the test and the
server: it turns a stop signal into SIGTERM, a "smart" shutdown that waits for every client,
and the server outlived :meth:`PostgresCluster.stop`).
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from live_helpers import free_port


def find_pg_bin() -> Path | None:
    """The folder of ``initdb`` and ``postgres``, or None."""
    cands = [os.environ.get("SKYROUTE_PG_BIN", "")]
    cands += sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)
    which = shutil.which("initdb")
    cands.append(str(Path(which).parent) if which else "")
    for c in cands:
        if c and (Path(c) / "initdb").exists() and (Path(c) / "postgres").exists():
            return Path(c)
    return None


def pg_bin() -> Path:
    """:func:`find_pg_bin`, or skip the test with the reason."""
    found = find_pg_bin()
    if found is None:
        pytest.skip("no PostgreSQL server binaries (initdb, postgres): apt-get install postgresql")
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root and there is no `postgres` user to run the server as")
    return found


class PostgresCluster:
    """A fresh cluster in a temporary folder, listening on 127.0.0.1 (a free port); trust auth."""

    def __init__(self, bin_dir: Path) -> None:
        self.bin = bin_dir
        self.root = Path(tempfile.mkdtemp(prefix="skyroute-pg-"))
        self.data, self.sock = self.root / "data", self.root / "sock"
        self.sock.mkdir()
        self.port = free_port()
        self.dsn = f"postgresql://postgres@127.0.0.1:{self.port}/postgres"
        self.proc: subprocess.Popen[bytes] | None = None
        self._as: list[str] = []
        self._ids: dict[str, object] = {}
        if os.geteuid() == 0:
            pw = pwd.getpwnam("postgres")
            os.chmod(self.root, 0o755)
            for p in (self.root, self.sock):
                os.chown(p, pw.pw_uid, pw.pw_gid)
            self._as = ["runuser", "-u", "postgres", "--"]
            self._ids = {"user": pw.pw_uid, "group": pw.pw_gid, "extra_groups": []}
        subprocess.run(
            [
                *self._as,
                str(self.bin / "initdb"),
                "-D",
                str(self.data),
                "-U",
                "postgres",
                "-A",
                "trust",
                "-E",
                "UTF8",
                "--no-sync",
            ],
            check=True,
            capture_output=True,
        )

    def start(self) -> PostgresCluster:
        if self.proc is not None and self.proc.poll() is None:
            raise RuntimeError("the cluster is already running")
        with open(self.root / "server.log", "ab") as log:
            self.proc = self._popen(log)
        import psycopg

        deadline = time.monotonic() + 30
        while True:
            try:
                psycopg.connect(self.dsn, connect_timeout=2).close()
                return self
            except psycopg.OperationalError:
                if time.monotonic() > deadline or self.proc.poll() is not None:
                    raise RuntimeError(f"postgres did not start; see {self.root / 'server.log'}") from None
                time.sleep(0.1)

    def _popen(self, log: object) -> subprocess.Popen[bytes]:
        return subprocess.Popen(
            [
                str(self.bin / "postgres"),
                "-D",
                str(self.data),
                "-p",
                str(self.port),
                "-k",
                str(self.sock),
                "-c",
                "listen_addresses=127.0.0.1",
                "-c",
                "fsync=off",
                "-c",
                "max_connections=200",
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            **self._ids,  # type: ignore[arg-type]
        )

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # fast shutdown (SIGTERM, smart, waits for clients)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.send_signal(signal.SIGQUIT)  # immediate shutdown (crash recovery at start)
                self.proc.wait(timeout=60)
        self.proc = None

    def __enter__(self) -> PostgresCluster:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
        shutil.rmtree(self.root, ignore_errors=True)
