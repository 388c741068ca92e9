#!/usr/bin/env python3
"""Writes tests/data/means.json: reference rotation means computed with scipy.

    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install numpy scipy
    /tmp/venv/bin/python scripts/gen_mean_reference.py > tests/data/means.json

Random sets (seeded, so the file is reproducible) of sizes 1, 2, 3, 10 and 1000, uniform on
SO(3) or clustered about a random centre, unweighted and weighted (weights in [0, 2) with some
exact zeros). For every set:

- "chordal": scipy's `Rotation.mean` (the dominant eigenvector of Σ wᵢ qᵢqᵢᵀ; Markley et al.
  2007), the reference the Rust chordal mean must meet within 1e-12;
- for the clustered sets, where the minimisers are unique and the plain iterations below
  converge, three more references computed here only from scipy's own log/exp
  (`as_rotvec`, `from_rotvec`) and its weighted `Rotation.mean`, independently of the Rust
  code's Newton steps and guards:
  - "geodesic": Hartley et al. 2013's L2 iteration R ← R exp(Σ wᵢ log(RᵀRᵢ) / Σ wᵢ), run until
    the step is below 1e-15 rad;
  - "geodesic_median": Weiszfeld on SO(3), R ← R exp(Σ (wᵢ/θᵢ) log(RᵀRᵢ) / Σ wᵢ/θᵢ);
  - "chordal_median": majorise-minimise, R ← the weighted chordal mean with weights
    wᵢ/‖R − Rᵢ‖_F (scipy's weighted `Rotation.mean`), which lowers Σ wᵢ‖R − Rᵢ‖_F every step.
  All three start from scipy's chordal mean, as the Rust code does.

Quaternions are written scalar first, [w, x, y, z]; means canonical (w ≥ 0).
"""

import json
import sys

import numpy as np
import scipy
from scipy.spatial.transform import Rotation

SEED = 17_2013
MAX_ITERATIONS = 100_000
STEP_TOL = 1e-15


def wxyz(r):
    x, y, z, w = r.as_quat()
    q = np.array([w, x, y, z])
    if q[0] < 0:
        q = -q
    return [float(c) for c in q]


def from_wxyz(q):
    q = np.asarray(q)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def unit_quaternions(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def cluster(rng, n, spread):
    centre = Rotation.from_quat(unit_quaternions(rng, 1)[0])
    offsets = Rotation.from_rotvec(rng.standard_normal((n, 3)) * spread)
    r = centre * offsets
    x = r.as_quat()
    return x[:, [3, 0, 1, 2]]


def weights_for(rng, n):
    w = rng.uniform(0.0, 2.0, n)
    if n >= 3:
        w[rng.integers(0, n)] = 0.0
    return w


def karcher(rots, w):
    r = rots.mean(weights=w)
    for it in range(MAX_ITERATIONS):
        v = (r.inv() * rots).as_rotvec()
        step = (w[:, None] * v).sum(axis=0) / w.sum()
        r = r * Rotation.from_rotvec(step)
        if np.linalg.norm(step) < STEP_TOL:
            return r, it + 1
    raise RuntimeError("Karcher iteration did not converge")


def weiszfeld(rots, w):
    r = rots.mean(weights=w)
    for it in range(MAX_ITERATIONS):
        v = (r.inv() * rots).as_rotvec()
        theta = np.linalg.norm(v, axis=1)
        if np.any((theta == 0.0) & (w > 0)):
            raise RuntimeError("Weiszfeld iterate on a data point")
        a = np.where(w > 0, w / np.where(theta > 0, theta, 1.0), 0.0)
        step = (a[:, None] * v).sum(axis=0) / a.sum()
        r = r * Rotation.from_rotvec(step)
        if np.linalg.norm(step) < STEP_TOL:
            return r, it + 1
    raise RuntimeError("Weiszfeld iteration did not converge")


def chordal_median(rots, w):
    r = rots.mean(weights=w)
    m = rots.as_matrix()
    for it in range(MAX_ITERATIONS):
        d = np.linalg.norm(m - r.as_matrix()[None], axis=(1, 2))
        if np.any((d == 0.0) & (w > 0)):
            raise RuntimeError("MM iterate on a data point")
        a = np.where(w > 0, w / np.where(d > 0, d, 1.0), 0.0)
        nxt = rots.mean(weights=a)
        step = (r.inv() * nxt).magnitude()
        r = nxt
        if step < STEP_TOL:
            return r, it + 1
    raise RuntimeError("chordal median iteration did not converge")


def main():
    rng = np.random.default_rng(SEED)
    sets = []
    for kind in ("uniform", "cluster"):
        for n in (1, 2, 3, 10, 1000):
            for weighted in (False, True):
                q = unit_quaternions(rng, n) if kind == "uniform" else cluster(rng, n, 0.3)
                w = weights_for(rng, n) if weighted else None
                if weighted and not np.any(w > 0):
                    w[0] = 1.0
                rots = from_wxyz(q)
                entry = {
                    "label": f"{kind}-{n}-{'weighted' if weighted else 'unweighted'}",
                    "quaternions": q.tolist(),
                    "weights": None if w is None else w.tolist(),
                    "chordal": wxyz(rots.mean(weights=w)),
                }
                if kind == "cluster" and n >= 3:
                    ww = np.ones(n) if w is None else w
                    for name, solve in (
                        ("geodesic", karcher),
                        ("geodesic_median", weiszfeld),
                        ("chordal_median", chordal_median),
                    ):
                        r, iterations = solve(rots, ww)
                        entry[name] = wxyz(r)
                        entry[f"{name}_iterations"] = iterations
                sets.append(entry)
    about = (
        "Rotation means from scipy " + scipy.__version__ + " (numpy " + np.__version__
        + "), by scripts/gen_mean_reference.py: chordal = Rotation.mean; geodesic, "
        "geodesic_median, chordal_median = plain iterations on scipy's log/exp from the "
        "chordal mean (see the script). Quaternions [w, x, y, z], means canonical."
    )
    # One set a line: the 1000-rotation sets stay readable and the file small.
    out = sys.stdout
    out.write("{\n" + f' "about": {json.dumps(about)},\n "seed": {SEED},\n "sets": [\n')
    out.write(",\n".join("  " + json.dumps(entry) for entry in sets))
    out.write("\n ]\n}\n")


if __name__ == "__main__":
    main()
