#!/usr/bin/env python3
"""Paced mixed load through a load balancer on 127.0.0.1, with SIGTERM to one backend mid-run.

Stdlib only. Sends --requests requests spread evenly over --seconds from --threads threads; when
half of them have been sent it sends SIGTERM to --kill-pid. With --drain-port (that backend's
own port), a large request (a few seconds of work) is sent straight to it just before the
SIGTERM and must still be answered 200: the backend finishes what is in flight.
A failure is a status >= 500 or a connection error; 4xx answers to the invalid bodies are
expected and are not failures. Exit status 1 if any request failed.
"""

import argparse
import http.client
import json
import os
import random
import signal
import sys
import threading
import time
from collections import Counter

Q = [[1, 0, 0, 0]]


def bodies(seed):
    rng = random.Random(seed)
    big = [[rng.gauss(0, 1) for _ in range(4)] for _ in range(20000)]
    d, c = "/v1/distances", "/v1/rotations/convert"
    j = {"Content-Type": "application/json"}
    enc = lambda v: json.dumps(v, separators=(",", ":")).encode()  # noqa: E731
    return [
        # (weight, method, path, headers, body)
        (4, "POST", d, j, enc({"a": {"quaternions": Q}, "b": {"matrices": [[[1, 0, 0], [0, 0, -1], [0, 1, 0]]]},
                               "metrics": "all", "euler_sequence": "ZYX", "summary": True})),
        # About 1.6 MB: parsed on the blocking pool, a few ms of work in flight at the SIGTERM.
        (1, "POST", d, j, enc({"a": {"quaternions": big}, "b": {"quaternions": big[::-1]},
                               "metrics": "all", "euler_sequence": "xyz", "summary": True})),
        (3, "POST", c, j, enc({"rotations": {"euler": [[0.1, 0.2, 0.3]], "sequence": "ZYX"},
                               "to": ["quaternion", "matrix", "euler"], "euler_sequence": "xyz"})),
        (2, "GET", "/healthz", {}, None),
        (1, "GET", "/v1/distances/metrics", {}, None),
        (1, "POST", d, j, enc({"a": {"quaternions": [[0, 0, 0, 0]]}, "b": {"quaternions": Q}})),  # 422
        (1, "POST", d, j, b"{not json"),  # 400
    ]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True, help="the balancer's port on 127.0.0.1")
    ap.add_argument("--requests", type=int, default=2000)
    ap.add_argument("--seconds", type=float, default=20)
    ap.add_argument("--threads", type=int, default=4)
    ap.add_argument("--kill-pid", type=int, required=True)
    ap.add_argument("--kill-at", type=float, default=0.5, help="fraction of requests sent")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--drain-port", type=int, help="the killed backend's own port")
    ap.add_argument("--drain-pairs", type=int, default=400_000)
    args = ap.parse_args()

    kinds = bodies(args.seed)
    drain = {}
    if args.drain_port:
        rng = random.Random(args.seed)
        qs = [[rng.gauss(0, 1) for _ in range(4)] for _ in range(args.drain_pairs)]
        drain["body"] = json.dumps({"a": {"quaternions": qs}, "b": {"quaternions": qs[::-1]},
                                    "metrics": "all", "euler_sequence": "xyz"}).encode()
        del qs

    def drain_request():
        conn = http.client.HTTPConnection("127.0.0.1", args.drain_port, timeout=120)
        t0 = time.monotonic()
        try:
            conn.request("POST", "/v1/distances", body=drain["body"],
                         headers={"Content-Type": "application/json"})
            resp = conn.getresponse()
            n = len(resp.read())
            drain["result"] = f"{resp.status} ({n} bytes in {time.monotonic() - t0:.2f} s)"
            drain["ok"] = resp.status == 200
        except (OSError, http.client.HTTPException) as e:
            drain["result"] = f"{type(e).__name__}: {e}"
            drain["ok"] = False
        finally:
            conn.close()

    def kill_backend():
        os.kill(args.kill_pid, signal.SIGTERM)
        killed_at[0] = (sent[0], time.monotonic() - t_start)
    weights = [k[0] for k in kinds]
    lock = threading.Lock()
    sent = [0]
    killed_at = [None]
    killing = [False]
    statuses = Counter()
    failures = []
    per_thread = args.requests // args.threads
    interval = args.seconds / per_thread
    t_start = time.monotonic()

    def run(i):
        rng = random.Random(args.seed + i)
        conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=60)
        for n in range(per_thread):
            due = t_start + n * interval
            now = time.monotonic()
            if due > now:
                time.sleep(due - now)
            with lock:
                sent[0] += 1
                if not killing[0] and sent[0] >= args.kill_at * args.requests:
                    killing[0] = True
                    if args.drain_port:
                        drain["thread"] = threading.Thread(target=drain_request)
                        drain["thread"].start()
                        # Let the large body reach the backend and its computation start.
                        threading.Timer(0.5, kill_backend).start()
                    else:
                        kill_backend()
            _, method, path, headers, body = rng.choices(kinds, weights)[0]
            try:
                conn.request(method, path, body=body, headers=headers)
                resp = conn.getresponse()
                resp.read()
                status = resp.status
                if resp.getheader("Connection", "").lower() == "close":
                    conn.close()
                    conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=60)
            except (OSError, http.client.HTTPException) as e:
                status = f"conn:{type(e).__name__}"
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=60)
            with lock:
                statuses[status] += 1
                if not isinstance(status, int) or status >= 500:
                    failures.append(f"{method} {path} -> {status} at {time.monotonic() - t_start:.2f}s")
        conn.close()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(args.threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if "thread" in drain:
        drain["thread"].join()
    elapsed = time.monotonic() - t_start
    total = sum(statuses.values())
    print(f"load: {total} requests in {elapsed:.1f} s through 127.0.0.1:{args.port}; "
          f"SIGTERM to pid {args.kill_pid} after request {killed_at[0][0]} "
          f"at {killed_at[0][1]:.2f} s" if killed_at[0] else "load: SIGTERM never sent")
    print("statuses: " + ", ".join(f"{k}={v}" for k, v in sorted(statuses.items(), key=lambda kv: str(kv[0]))))
    print(f"failed (>= 500 or connection error): {len(failures)}")
    for f in failures[:20]:
        print(f"  {f}")
    drain_bad = False
    if args.drain_port:
        print(f"in-flight request to the killed backend: {drain.get('result', 'never sent')}")
        drain_bad = not drain.get("ok")
    return 1 if failures or killed_at[0] is None or drain_bad else 0


if __name__ == "__main__":
    sys.exit(main())
