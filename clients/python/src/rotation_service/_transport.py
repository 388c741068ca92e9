"""HTTP: one urllib3 pool, the transport choice, retries after Retry-After, answers decoded."""

from __future__ import annotations

import email.utils
import json
import secrets
import time
from typing import Any, Literal

import urllib3

from ._answer import Answer
from ._errors import ProblemError
from ._npy import multipart_chunks, read_npz
from ._request import all_finite, arrays_of, as_json_tree, dumps, without_arrays

__version__ = "0.1.0"

Accept = Literal["data", "svg"]
_SHORT = {"application/json": "json", "application/x-npz": "npz", "image/svg+xml": "svg"}


def retry_after_seconds(value: str | None, default: float = 1.0) -> float:
    """A ``Retry-After`` header (delta-seconds, or an HTTP date) in seconds from now."""
    if value is None or not value.strip():
        return default
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return default
    return max(0.0, when.timestamp() - time.time())


class Transport:
    """Sends a request tree (see ``_request``) as JSON or NPY parts and decodes the answer."""

    def __init__(self, url: str, api_key: str | None, timeout: float, retries: int,
                 binary_threshold: int) -> None:
        self.base = url.rstrip("/")
        self.api_key = api_key
        self.timeout = urllib3.Timeout(connect=timeout, read=timeout)
        self.retries = retries
        self.binary_threshold = binary_threshold
        self.pool = urllib3.PoolManager(num_pools=4, maxsize=4, retries=False)
        #: The transport of the last request: ``("json" | "npy", "json" | "npz" | "svg")``.
        self.last: tuple[str, str] = ("", "")

    def close(self) -> None:
        self.pool.clear()

    def _headers(self, content_type: str | None, accept: str) -> dict[str, str]:
        headers = {"Accept": accept, "User-Agent": f"rotation-service-python/{__version__}"}
        if content_type is not None:
            headers["Content-Type"] = content_type
        if self.api_key is not None:
            headers["Authorization"] = f"Bearer {self.api_key}"
        return headers

    def post(self, path: str, tree: dict[str, Any], accept: Accept = "data",
             answer_values: int = 0) -> Answer | bytes:
        """POST ``tree``: NPY parts and an NPZ answer when its arrays hold at least
        ``binary_threshold`` bytes (or a NaN, which JSON cannot carry), JSON below; an answer
        of about ``answer_values`` numbers of that size is asked for as NPZ either way."""
        arrays = arrays_of(tree)
        nbytes = sum(a.nbytes for _, a in arrays)
        binary = nbytes >= self.binary_threshold or not all_finite(arrays)
        if accept == "svg":
            want = "image/svg+xml"
        elif binary or 8 * answer_values >= self.binary_threshold:
            want = "application/x-npz"
        else:
            want = "application/json"
        body: list[Any] | bytes
        if binary:
            boundary = "rotsvc-" + secrets.token_hex(16)
            rest = without_arrays(tree)
            body = multipart_chunks(boundary, dumps(rest) if rest else None, arrays)
            headers = self._headers(f"multipart/form-data; boundary={boundary}", want)
            headers["Content-Length"] = str(sum(memoryview(c).nbytes for c in body))
        else:
            body = dumps(as_json_tree(tree))
            headers = self._headers("application/json", want)
        self.last = ("npy" if binary else "json", _SHORT[want])
        return self._send("POST", path, body, headers)

    def get(self, path: str) -> Any:
        answer = self._send("GET", path, None, self._headers(None, "application/json"))
        return answer.meta if isinstance(answer, Answer) else answer

    def _send(self, method: str, path: str, body: list[Any] | bytes | None,
              headers: dict[str, str]) -> Answer | bytes:
        attempt = 0
        while True:
            resp = self.pool.urlopen(method, self.base + path, body=body, headers=headers,
                                     preload_content=False, redirect=False,
                                     timeout=self.timeout)
            try:
                data = _read_body(resp)
            finally:
                resp.release_conn()
            if resp.status in (429, 503) and attempt < self.retries:
                attempt += 1
                time.sleep(retry_after_seconds(resp.headers.get("Retry-After")))
                continue
            return _decode(resp.status, resp.reason or "", resp.headers.get("Content-Type", ""),
                           data)


def _read_body(resp: urllib3.BaseHTTPResponse) -> bytearray:
    """The whole body in one writable buffer; read straight into it (no copy) when the body
    is neither compressed nor chunked."""
    length = resp.headers.get("Content-Length")
    raw = getattr(resp, "_fp", None)
    if length is not None and "Content-Encoding" not in resp.headers and hasattr(raw, "readinto"):
        size = int(length)
        buf = bytearray(size)
        view = memoryview(buf)
        got = 0
        while got < size:
            n = raw.readinto(view[got:])  # type: ignore[union-attr]
            if not n:
                raise urllib3.exceptions.ProtocolError(
                    f"the answer ended after {got} of {size} bytes")
            got += n
        return buf
    return bytearray(resp.read())


def _media_type(content_type: str) -> str:
    return content_type.split(";", 1)[0].strip().lower()


def _decode(status: int, reason: str, content_type: str, data: bytearray) -> Answer | bytes:
    media = _media_type(content_type)
    if 200 <= status < 300:
        if media == "application/x-npz":
            members, meta = read_npz(data)
            return Answer(meta, members)
        if media.endswith("json"):
            return Answer(json.loads(data))
        return bytes(data)
    if media.endswith("json"):
        try:
            problem = json.loads(data)
        except ValueError:
            problem = None
        if isinstance(problem, dict):
            raise ProblemError.from_json(problem, status)
    text = data[:500].decode("utf-8", errors="replace")
    raise ProblemError(status, title=reason, detail=text)
