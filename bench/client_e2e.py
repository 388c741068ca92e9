"""The Python client against the raw multipart request of the README, side by side (issue 31).

    python bench/client_e2e.py --url http://127.0.0.1:8080 [--pairs 1000000] [--rounds 7]

Needs numpy, scipy, requests and the client (``pip install ./clients/python``) in the venv, and
a running server. Times, in alternating rounds on the same 1e6 random quaternion pairs:

* ``raw``: what the README's "Binary arrays" section shows: ``np.save`` of each side into a
  BytesIO, ``requests.post(files=...)`` with ``Accept: application/x-npz``, and
  ``np.load(io.BytesIO(r.content))["distances.geodesic"]``;
* ``client``: ``Client(url).distances(qa, qb, metrics="geodesic")["geodesic"]`` (NPY parts
  and an NPZ answer, chosen by the default threshold).

Each round runs both, in an order that alternates, after one warm-up call of each; the two
answers are checked equal. Prints one JSON line: the best and median seconds of each and
``ratio`` = client best / raw best (the target: ≤ 1.2), with the median ratio of the rounds.
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import time

import numpy as np
import requests
from scipy.spatial.transform import Rotation

from rotation_service import Client


def npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(a, dtype="<f8"))
    return buf.getvalue()


def raw(url: str, session: requests.Session, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    r = session.post(url + "/v1/distances",
                     files={"a.quaternions": npy(qa), "b.quaternions": npy(qb),
                            "request": (None, '{"metrics": ["geodesic"]}', "application/json")},
                     headers={"Accept": "application/x-npz"})
    r.raise_for_status()
    return np.load(io.BytesIO(r.content))["distances.geodesic"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--pairs", type=int, default=1_000_000)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    url = args.url.rstrip("/")
    qa = Rotation.random(args.pairs, random_state=1).as_quat(scalar_first=True)
    qb = Rotation.random(args.pairs, random_state=2).as_quat(scalar_first=True)
    client = Client(url)
    session = requests.Session()

    def run_client() -> np.ndarray:
        return client.distances(qa, qb, metrics="geodesic")["geodesic"]

    def run_raw() -> np.ndarray:
        return raw(url, session, qa, qb)

    ours, theirs = run_client(), run_raw()          # warm-up, and the answers agree
    assert client.last_transport == ("npy", "npz"), client.last_transport
    np.testing.assert_array_equal(ours, theirs)
    times: dict[str, list[float]] = {"client": [], "raw": []}
    for i in range(args.rounds):
        order = [("client", run_client), ("raw", run_raw)]
        for name, fn in order if i % 2 == 0 else order[::-1]:
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    ratios = [c / r for c, r in zip(times["client"], times["raw"])]
    print(json.dumps({
        "bench": "client_e2e", "pairs": args.pairs, "rounds": args.rounds,
        "client_best_s": min(times["client"]), "raw_best_s": min(times["raw"]),
        "client_median_s": statistics.median(times["client"]),
        "raw_median_s": statistics.median(times["raw"]),
        "ratio": min(times["client"]) / min(times["raw"]),
        "ratio_median_of_rounds": statistics.median(ratios),
        "target": 1.2,
    }))


if __name__ == "__main__":
    main()
