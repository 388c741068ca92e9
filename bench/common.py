"""What the bench scripts share: result rows as JSON lines, one request on a fresh connection,
the server's memory from /proc, and NPY parts in a multipart body framed as `curl -F` does."""
import http.client
import io
import json
import time

import numpy as np

_log = None
BOUNDARY = "rotsvc-bench-7c0ffee"


def open_log(path):
    """Also write every row that `emit` prints to `path`."""
    global _log
    _log = open(path, "w")


def emit(**fields):
    line = json.dumps(fields)
    print(line, flush=True)
    if _log:
        _log.write(line + "\n")
        _log.flush()


def post(port, path, body, content_type="application/json", accept=None, timeout=600, host="127.0.0.1",
         extra_headers=None):
    """One request on a fresh connection: (status, response bytes, seconds first byte → last byte)."""
    conn = http.client.HTTPConnection(host, port, timeout=timeout)
    conn.connect()
    headers = {"Content-Type": content_type, **(extra_headers or {})}
    if accept:
        headers["Accept"] = accept
    t0 = time.perf_counter()
    conn.request("POST", path, body=body, headers=headers)
    resp = conn.getresponse()
    data = resp.read()
    seconds = time.perf_counter() - t0
    conn.close()
    return resp.status, data, seconds


def proc_status(pid):
    """VmHWM and VmRSS of a process, in bytes."""
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmHWM", "VmRSS"):
                out[k] = int(v.split()[0]) * 1024  # kB → bytes
    return out


def npy(a):
    """The NPY file numpy writes for `a` as little-endian float64."""
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(a, dtype="<f8"))
    return buf.getvalue()


def multipart(parts):
    """`parts`: [(name, bytes)], the part named "request" JSON and the others NPY files →
    (content type, body)."""
    chunks = []
    for name, data in parts:
        ctype = "application/json" if name == "request" else "application/octet-stream"
        chunks.append(
            f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="{name}"; filename="{name}.npy"\r\n'
            f"Content-Type: {ctype}\r\n\r\n".encode()
        )
        chunks.append(data)
        chunks.append(b"\r\n")
    chunks.append(f"--{BOUNDARY}--\r\n".encode())
    return f"multipart/form-data; boundary={BOUNDARY}", b"".join(chunks)
