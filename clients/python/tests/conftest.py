"""The service under test: $ROTSVC_URL if set, else the release binary $ROTSVC_BIN started on a
free 127.0.0.1 port for the session (stopped at the end)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotation_service import Client

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
DATA = HERE / "data"
#: The TUM RGB-D files (Sturm et al., IROS 2012, CC BY 4.0) the repository carries.
TUM = Path(os.environ.get("ROTSVC_TUM_DIR", REPO / "tests" / "data" / "tum"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait(url: str, proc: subprocess.Popen[bytes], seconds: float = 30.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the service exited with {proc.returncode} before it was ready")
        try:
            with urllib.request.urlopen(url + "/readyz", timeout=2) as r:
                if r.status == 200:
                    return
        except (urllib.error.URLError, OSError):
            time.sleep(0.05)
    raise RuntimeError(f"{url}/readyz did not answer within {seconds}s")


@pytest.fixture(scope="session")
def url() -> Any:
    if os.environ.get("ROTSVC_URL"):
        yield os.environ["ROTSVC_URL"].rstrip("/")
        return
    binary = os.environ.get("ROTSVC_BIN")
    if not binary:
        if os.environ.get("CI"):
            pytest.fail("set ROTSVC_BIN (a release binary) or ROTSVC_URL")
        pytest.skip("set ROTSVC_BIN (a release binary) or ROTSVC_URL")
    port = _free_port()
    base = f"http://127.0.0.1:{port}"
    env = {**os.environ, "ROTSVC_BIND": f"127.0.0.1:{port}", "ROTSVC_LOG": "warn"}
    env.pop("ROTSVC_API_KEYS", None)
    proc = subprocess.Popen([binary], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait(base, proc)
        yield base
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=40)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="session")
def client(url: str) -> Client:
    """The default client (JSON for these tests' small arrays)."""
    return Client(url)


@pytest.fixture(scope="session")
def json_client(url: str) -> Client:
    """Always JSON in and out."""
    return Client(url, binary_threshold=1 << 62)


@pytest.fixture(scope="session")
def npy_client(url: str) -> Client:
    """Always NPY parts in, NPZ out."""
    return Client(url, binary_threshold=0)


def raw_post(url: str, path: str, body: dict[str, Any]) -> Any:
    """The JSON answer of a JSON request, by the standard library alone (the reference for
    what the client makes of an answer)."""
    req = urllib.request.Request(url + path, data=json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def rounded(x: Any, decimals: int = 12) -> Any:
    """Inputs whose shortest decimal form has at most 13 digits, so that the service's JSON
    parser reads them exactly (see test_transports.py): then JSON and NPY carry the same bits."""
    return np.round(np.asarray(x, dtype=np.float64), decimals)


def tum_dir() -> Path:
    if (TUM / "freiburg1_xyz-groundtruth.txt").exists():
        return TUM
    if os.environ.get("CI"):
        pytest.fail(f"the TUM files are missing from {TUM}")
    pytest.skip(f"the TUM files are not in {TUM} (set ROTSVC_TUM_DIR)")
