"""ProblemError on bad input (both transports), per-item errors, retries after Retry-After on
429/503 (against a stub server in this file), and connection errors raised as they come."""

from __future__ import annotations

import http.server
import json
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import urllib3

from rotation_service import Client, Euler, ProblemError

INVALID = "urn:rotation-service:problem:invalid-request"


@pytest.mark.parametrize("kind", ["json", "npy"])
def test_zero_quaternion_is_a_422_naming_it(url: str, kind: str) -> None:
    c = Client(url, binary_threshold=0 if kind == "npy" else 1 << 62)
    a = np.array([[1.0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0]])
    with pytest.raises(ProblemError) as e:
        c.distances(a, a)
    p = e.value
    assert c.last_transport[0] == kind
    assert p.status == 422 and p.type == INVALID and p.title == "Invalid request"
    assert p.errors and p.errors[0][0] == "/a/quaternions/1"
    assert "quaternion" in p.errors[0][1] and "/a/quaternions/1" in p.detail
    assert p.problem["status"] == 422
    assert "422" in str(p)


def test_bad_option_names_its_pointer(client: Client) -> None:
    with pytest.raises(ProblemError) as e:
        client.distances([1.0, 0, 0, 0], [1.0, 0, 0, 0], metrics="phi7")
    assert e.value.status == 422 and any(p == "/metrics" or p.startswith("/metrics")
                                         for p, _ in e.value.errors)


def test_bad_euler_sequence(client: Client) -> None:
    with pytest.raises(ProblemError) as e:
        client.convert(Euler([[0.1, 0.2, 0.3]], "ZZX"))
    assert e.value.status == 422 and e.value.errors


def test_reflection_is_an_error_not_a_rotation(client: Client) -> None:
    with pytest.raises(ProblemError) as e:
        client.convert(np.diag([1.0, 1.0, -1.0]))
    assert [p for p, _ in e.value.errors] == ["/rotations/matrices/0"]


def test_a_single_bad_fit_is_a_plain_422(client: Client) -> None:
    pts = np.eye(3)
    with pytest.raises(ProblemError) as e:
        client.fit(pts, pts, weights=[0.0, 0.0, 0.0])
    assert e.value.status == 422 and e.value.errors[0][0] == "/weights"


def test_unknown_route_is_a_problem(client: Client) -> None:
    with pytest.raises(ProblemError) as e:
        client.post("/v1/no-such-thing", {"a": 1})
    assert e.value.status == 404


class Stub(http.server.BaseHTTPRequestHandler):
    """Answers the queued (status, headers, body) in turn, then 200 with an empty distances."""

    queue: list[tuple[int, dict[str, str], bytes]] = []
    seen: list[float] = []
    headers_seen: list[dict[str, str]] = []

    def do_POST(self) -> None:  # noqa: N802
        self.rfile.read(int(self.headers.get("Content-Length", 0)))
        Stub.seen.append(time.monotonic())
        Stub.headers_seen.append(dict(self.headers.items()))
        if Stub.queue:
            status, headers, body = Stub.queue.pop(0)
        else:
            status, headers = 200, {"Content-Type": "application/json"}
            body = b'{"count": 1, "distances": {"geodesic": [0.5]}}'
        self.send_response(status)
        for k, v in headers.items():
            self.send_header(k, v)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: Any) -> None:
        pass


@pytest.fixture()
def stub() -> Iterator[str]:
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Stub)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    Stub.queue, Stub.seen, Stub.headers_seen = [], [], []
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def busy(status: int, retry_after: str) -> tuple[int, dict[str, str], bytes]:
    body = json.dumps({"type": "urn:rotation-service:problem:overloaded", "title": "Busy",
                       "status": status, "detail": "try again"}).encode()
    return status, {"Content-Type": "application/problem+json", "Retry-After": retry_after}, body


def test_503_is_retried_after_retry_after(stub: str) -> None:
    Stub.queue = [busy(503, "1"), busy(429, "0")]
    start = time.monotonic()
    d = Client(stub, retries=3).distances([1.0, 0, 0, 0], [1.0, 0, 0, 0])
    assert d["geodesic"].tolist() == [0.5]
    assert len(Stub.seen) == 3
    assert Stub.seen[1] - Stub.seen[0] >= 0.95       # waited the 1 s the first Retry-After asked for
    assert time.monotonic() - start < 5


def test_retries_run_out_into_the_last_problem(stub: str) -> None:
    Stub.queue = [busy(503, "0")] * 3
    with pytest.raises(ProblemError) as e:
        Client(stub, retries=2).distances([1.0, 0, 0, 0], [1.0, 0, 0, 0])
    assert e.value.status == 503 and e.value.title == "Busy" and len(Stub.seen) == 3


def test_no_retries_when_told_so(stub: str) -> None:
    Stub.queue = [busy(503, "0")]
    with pytest.raises(ProblemError):
        Client(stub, retries=0).distances([1.0, 0, 0, 0], [1.0, 0, 0, 0])
    assert len(Stub.seen) == 1


def test_a_non_problem_error_is_a_problem_error_too(stub: str) -> None:
    Stub.queue = [(502, {"Content-Type": "text/html"}, b"<html>bad gateway</html>")]
    with pytest.raises(ProblemError) as e:
        Client(stub).distances([1.0, 0, 0, 0], [1.0, 0, 0, 0])
    assert e.value.status == 502 and e.value.type == "about:blank"
    assert "bad gateway" in e.value.detail and len(Stub.seen) == 1


def test_a_refused_connection_surfaces_as_itself() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]      # closed when the block ends: nobody listens there
    start = time.monotonic()
    with pytest.raises(urllib3.exceptions.HTTPError) as e:
        Client(f"http://127.0.0.1:{port}").distances([1.0, 0, 0, 0], [1.0, 0, 0, 0])
    assert not isinstance(e.value, ProblemError)
    assert isinstance(e.value, urllib3.exceptions.NewConnectionError)
    assert time.monotonic() - start < 2            # no retries, no back-off


def test_the_api_key_is_sent_as_a_bearer_token(stub: str) -> None:
    Client(stub, api_key="s3cret").distances([1.0, 0, 0, 0], [1.0, 0, 0, 0])
    Client(stub).distances([1.0, 0, 0, 0], [1.0, 0, 0, 0])
    assert Stub.headers_seen[0]["Authorization"] == "Bearer s3cret"
    assert "Authorization" not in Stub.headers_seen[1]
    assert Stub.headers_seen[0]["Content-Type"] == "application/json"
