"""`make lab` starts JupyterLab on notebooks/, as root (containers, CI) too."""

import json
import os
import signal
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listed_notebooks(port: int, token: str, proc: subprocess.Popen, timeout: float = 90.0) -> list[str]:
    """The notebooks the server lists over its contents API (waits for it to start)."""
    deadline = time.monotonic() + timeout
    url = f"http://127.0.0.1:{port}/api/contents?token={token}"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"make lab exited with {proc.returncode}:\n{proc.stdout.read()}")
        try:
            with urllib.request.urlopen(url, timeout=5) as reply:
                return sorted(item["name"] for item in json.load(reply)["content"] if item["type"] == "notebook")
        except OSError:
            time.sleep(0.5)
    raise AssertionError(f"JupyterLab did not answer on port {port} within {timeout:.0f} s")


@pytest.mark.slow  # starts JupyterLab
def test_make_lab_serves_the_notebooks(tmp_path):
    """As whoever runs the tests (root in CI: --allow-root, which does nothing for anyone else)."""
    port, token = _free_port(), "her-lab-test"
    env = dict(os.environ, JUPYTER_RUNTIME_DIR=str(tmp_path / "runtime"), JUPYTER_CONFIG_DIR=str(tmp_path / "config"),
               JUPYTER_DATA_DIR=str(tmp_path / "data"), HOME=str(tmp_path))
    cmd = ["make", "-s", "lab", f"LAB_ARGS=--port={port} --port-retries=0 --IdentityProvider.token={token}"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        assert _listed_notebooks(port, token, proc) == NOTEBOOKS
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
