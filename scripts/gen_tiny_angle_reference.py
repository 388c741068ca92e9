#!/usr/bin/env python3
"""Exact distances between nearby rotations given as float quaternions: tests/data/tiny_angles.json.

Reference: mpmath 1.4.1 at 60 significant digits (numpy 2.4.6 draws the inputs), in a
development venv only:

    python3 -m venv /work/venv-ref && /work/venv-ref/bin/pip install mpmath==1.4.1 numpy scipy
    /work/venv-ref/bin/python scripts/gen_tiny_angle_reference.py

Each case is a pair of float64 quaternions [w, x, y, z] as a request would carry them: q1 a
random unit quaternion rounded to doubles (so not of unit length), q2 = q1 turned by an angle θ
from 1e-12 to 1e-6 rad about a random axis, rounded to doubles, with a random sign; some pairs
scaled by one common factor from 1e-3 to 1e3 (unnormalised inputs of one scale). The expected
values are computed from exactly these doubles: each quaternion normalised exactly, the half-angle
h of q̂1* q̂2 as atan2(|vec|, |w|) of their exact product, then Huynh's Φ2 = 2 sin(h/2), Φ3 = h,
Φ4 = 2 sin²(h/2), Φ5 = 2√2 sin h, Φ6 = 2h (eqs 18–23, 31–34), and Φ1 (ZYX) as the Euclidean
distance of the exact Euler angles in scipy's canonical domain (eq 17).

A few more cases scale q1 and q2 by different factors: float64 cannot give those tiny angles
exactly (the normalisation of two quaternions of different lengths rounds their tangential
difference at ε‖q‖); they are marked `"scales": "independent"` and the tests state the bound that
holds for them instead.
"""

import json
import os

import mpmath as mp
import numpy as np
from scipy.spatial.transform import Rotation

mp.mp.dps = 60
OUT = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "tiny_angles.json")


def mpq(q):
    return [mp.mpf(float(c)) for c in q]


def normalise(q):
    n = mp.sqrt(sum(c * c for c in q))
    return [c / n for c in q]


def mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]


def conj(q):
    return [q[0], -q[1], -q[2], -q[3]]


def euler_zyx(q):
    """scipy's intrinsic ZYX angles [a, b, c] (R = Rz(a) Ry(b) Rx(c)) in its canonical domain."""
    w, x, y, z = q
    # R = Rz(a) Ry(b) Rx(c): b = asin(-r20), a = atan2(r10, r00), c = atan2(r21, r22).
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + w * z)
    r20 = 2 * (x * z - w * y)
    r21 = 2 * (y * z + w * x)
    r22 = 1 - 2 * (x * x + y * y)
    b = mp.asin(max(mp.mpf(-1), min(mp.mpf(1), -r20)))
    a = mp.atan2(r10, r00)
    c = mp.atan2(r21, r22)
    return [a, b, c]


def expected(q1, q2):
    a, b = normalise(mpq(q1)), normalise(mpq(q2))
    rel = mul(conj(a), b)
    h = mp.atan2(mp.sqrt(rel[1] ** 2 + rel[2] ** 2 + rel[3] ** 2), abs(rel[0]))
    e1, e2 = euler_zyx(a), euler_zyx(b)
    # The convention is scipy's: its float angles agree to round-off.
    for q, e in ((a, e1), (b, e2)):
        xyzw = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
        assert np.allclose(Rotation.from_quat(xyzw).as_euler("ZYX"), [float(v) for v in e], atol=1e-12)
    phi1 = mp.sqrt(sum((u - v) ** 2 for u, v in zip(e1, e2)))
    return {
        "euler": float(phi1),
        "quaternion_difference": float(2 * mp.sin(h / 2)),
        "quaternion_angle": float(h),
        "quaternion_inner": float(2 * mp.sin(h / 2) ** 2),
        "frobenius": float(2 * mp.sqrt(2) * mp.sin(h)),
        "geodesic": float(2 * h),
    }


def turned(q, theta, axis):
    """q ⊗ exp(θ/2 · axis) in mpmath, rounded to doubles."""
    half = mp.mpf(theta) / 2
    axis = normalise([mp.mpf(0)] + [mp.mpf(float(c)) for c in axis])[1:]
    r = [mp.cos(half)] + [mp.sin(half) * c for c in axis]
    return [float(c) for c in mul(mpq(q), r)]


def main():
    rng = np.random.default_rng(20261225)
    cases = []
    for i in range(640):
        q1 = rng.normal(size=4)
        q1 = q1 / np.linalg.norm(q1)
        theta = 10 ** rng.uniform(-12, -6)
        q2 = np.array(turned(q1, theta, rng.normal(size=3)))
        if rng.random() < 0.5:
            q2 = -q2
        scales = "unit"
        if i % 4 == 1:
            s = 10 ** rng.uniform(-3, 3)
            q1, q2 = q1 * s, q2 * s
            scales = "common"
        elif i % 32 == 3:
            q1 = q1 * 10 ** rng.uniform(-3, 3)
            q2 = q2 * 10 ** rng.uniform(-3, 3)
            scales = "independent"
        cases.append(
            {
                "q1": [float(c) for c in q1],
                "q2": [float(c) for c in q2],
                "theta": theta,
                "scales": scales,
                "expected": expected(q1, q2),
            }
        )
    about = (
        "Pairs of float64 quaternions [w, x, y, z] about 1e-12 to 1e-6 rad apart and their "
        "distances Φ1 (ZYX) to Φ6 computed by mpmath 1.4.1 at 60 digits from exactly these "
        "doubles, each normalised exactly (scripts/gen_tiny_angle_reference.py)."
    )
    with open(OUT, "w") as f:
        json.dump({"about": about, "cases": cases}, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {len(cases)} cases to {OUT}")


if __name__ == "__main__":
    main()
