"""``skyroute serve`` as users run it: a subprocess on 127.0.0.1, and its refusals."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from skyroute.cli import main as cli_main
from skyroute.cli.serve import is_loopback

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
from live_helpers import free_port

SRC = Path(__file__).resolve().parents[2] / "src"


def test_serve_command_serves_the_default_map(tmp_path: Path) -> None:
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "skyroute", "serve", "--port", str(port), "--min-cell", "6", "-q"]
    log = tmp_path / "serve.log"
    with log.open("w") as err_file:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err_file)
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=2) as r:
                    assert json.loads(r.read())["status"] == "ok"
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    proc.kill()
                    proc.wait(timeout=10)
                    err = log.read_text()[-2000:]
                    pytest.fail(f"skyroute serve did not come up (exit {proc.returncode}): {err}")
                time.sleep(0.3)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/v1/maps", timeout=10) as r:
            maps = json.loads(r.read())["maps"]
        assert [m["id"] for m in maps] == ["helsinki"] and maps[0]["altitude_m"] == 20.0
        assert maps[0]["radius_m"] == 500.0
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_serve_refuses_an_open_bind_without_a_key(capsys: pytest.CaptureFixture[str],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    monkeypatch.delenv("SKYROUTE_API_KEY", raising=False)
    assert cli_main(["serve", "--host", "0.0.0.0", "--port", "9"]) == 2
    err = capsys.readouterr().err
    assert "API key" in err and "0.0.0.0" in err
    assert cli_main(["serve", "--host", "0.0.0.0", "--api-key", "short"]) == 2
    assert "at least 8" in capsys.readouterr().err
    assert cli_main(["serve", "nowhere.geojson", "--altitude", "20"]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli_main(["serve", "--port", "70000"]) == 2


def test_loopback_addresses() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("127.8.0.1") and is_loopback("::1")
    assert is_loopback("[::1]") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4") and not is_loopback("::")
    assert not is_loopback("example.org")
