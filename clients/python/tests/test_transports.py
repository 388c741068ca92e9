"""The same call gives the same arrays whichever transport carries it: JSON in and out, NPY
parts in with an NPZ answer, and a JSON request with an NPZ answer (a small request with a
large answer). Inputs are rounded to 12 decimals: the service's JSON parser (serde_json
without its float_roundtrip feature) reads some 17-digit decimals 1 ulp off, which NPY parts
do not; test_json_parser_reads_short_decimals_exactly pins the rounding that avoids it."""

from __future__ import annotations

import dataclasses
import json
import urllib.request
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from conftest import REPO, rounded
from rotation_service import Client, Euler, ProblemError, RotationVectors

TRAJ = REPO / "tests" / "data" / "trajectories"


def same(a: Any, b: Any, where: str = "") -> None:
    """Equal values and arrays, bit for bit (NaN equal to NaN), and equal types."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        np.testing.assert_array_equal(a, b, err_msg=where, strict=True)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, set(a), set(b))
        for k in a:
            same(a[k], b[k], f"{where}[{k!r}]")
        if hasattr(a, "summary"):
            same(a.summary, b.summary, f"{where}.summary")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, ProblemError):
        assert (a.status, a.type, a.errors) == (b.status, b.type, b.errors), where
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


@pytest.fixture(scope="module")
def clients(url: str) -> dict[str, Client]:
    return {"json": Client(url, binary_threshold=1 << 62),
            "npy": Client(url, binary_threshold=0),
            "json+npz": Client(url, binary_threshold=4096)}


def rots(seed: int, n: int) -> np.ndarray:
    return rounded(R.random(n, random_state=seed).as_quat(scalar_first=True))


def points(seed: int, shape: tuple[int, ...]) -> np.ndarray:
    return rounded(np.random.default_rng(seed).normal(size=shape))


CALLS: dict[str, Any] = {
    "distances": lambda c: c.distances(rots(1, 40), rots(2, 40), metrics="all",
                                       euler_sequence="ZYX", summary=True),
    "distances cross": lambda c: c.distances(rots(3, 30), rots(4, 30), pairing="cross",
                                             metrics=["geodesic", "phi4"]),
    "distances degrees": lambda c: c.distances(Euler(rounded(np.arange(30.0).reshape(10, 3)),
                                                     "xyz", degrees=True),
                                               RotationVectors(points(5, (10, 3)) * 50, degrees=True),
                                               degrees=True),
    "convert": lambda c: c.convert(rots(6, 200), to=["quaternion", "matrix", "rotation_vector",
                                                     "axis_angle", "euler"],
                                   euler_sequence="ZXZ"),
    "mean": lambda c: c.mean(rots(7, 50), weights=rounded(np.linspace(0.5, 2, 50)),
                             spread=["geodesic", "frobenius"]),
    "mean non-unique": lambda c: c.mean(RotationVectors([[0, 0, 0], [np.pi, 0, 0]])),
    "mean sets": lambda c: c.mean(np.stack([rots(8 + i, 9) for i in range(40)]),
                                  method="geodesic"),
    "fit": lambda c: c.fit(points(9, (30, 3)), points(10, (30, 3)), scale=True,
                           noise_sigma=0.01),
    "fit collinear": lambda c: c.fit([[0.0, 0, 0], [1, 1, 1], [2, 2, 2]],
                                     [[0.0, 0, 0], [1, -1, 1], [2, -2, 2]]),
    "fit batch": lambda c: c.fit(points(11, (60, 8, 3)), points(12, (60, 8, 3)),
                                 weights=np.where(np.arange(60)[:, None] == 7, 0.0,
                                                  np.ones((60, 8)))),
    "essential": lambda c: c.essential(points(13, (3, 3)),
                                       correspondences=(points(14, (5, 2)),
                                                        points(15, (5, 2)))),
    "essential batch": lambda c: c.essential(np.concatenate([points(16, (30, 3, 3)),
                                                             np.zeros((1, 3, 3))])),
    "covariance frames": lambda c: c.covariance(
        rounded(np.tile(np.eye(3), (40, 1, 1)) + points(17, (40, 3, 3)) * 0.01),
        np.tile(np.eye(3) * 1e-4, (40, 3, 1, 1)), degrees=True),
    "iso-error": lambda c: c.iso_error(0.7, deviation=(0, 3.14, 30), difference=(-0.7, 2.4, 30)),
    "ape": lambda c: c.ape(TRAJ / "synth_tum_reference.txt", TRAJ / "synth_tum_estimate.txt",
                           alignment="sim3", errors=["translation", "geodesic", "full"]),
    "rpe": lambda c: c.rpe(TRAJ / "synth_kitti_reference.txt", TRAJ / "synth_kitti_estimate.txt",
                           delta=1.0, delta_unit="meters", errors=["translation", "frobenius"]),
}


@pytest.mark.parametrize("name", list(CALLS))
def test_transports_give_the_same_results(clients: dict[str, Client], name: str) -> None:
    results = {}
    for kind, c in clients.items():
        results[kind] = CALLS[name](c)
        results[kind + " used"] = c.last_transport
    assert results["json used"] == ("json", "json")
    assert results["npy used"][1] == "npz"
    same(results["json"], results["npy"], name)
    same(results["json"], results["json+npz"], name)


def test_the_mixed_mode_is_used_for_a_large_answer(clients: dict[str, Client]) -> None:
    c = clients["json+npz"]
    c.distances(rots(3, 30), rots(4, 30), pairing="cross")
    assert c.last_transport == ("json", "npz")


def test_default_threshold_picks_the_transport(url: str) -> None:
    c = Client(url)
    c.distances(rots(1, 1000), rots(2, 1000))        # 64 kB of arrays
    assert c.last_transport == ("json", "json")
    big = R.random(40_000, random_state=3).as_quat(scalar_first=True)   # 1.28 MB each
    d = c.distances(big, big[::-1].copy())
    assert c.last_transport == ("npy", "npz")
    ref = (R.from_quat(big, scalar_first=True).inv()
           * R.from_quat(big[::-1], scalar_first=True)).magnitude()
    np.testing.assert_allclose(d["geodesic"], ref, atol=1e-12)


def test_nan_goes_as_npy_and_gets_the_services_422(client: Client) -> None:
    q = rots(1, 20)
    q[17, 2] = np.nan
    with pytest.raises(ProblemError) as e:
        client.distances(q, rots(2, 20))
    assert client.last_transport[0] == "npy"
    assert e.value.status == 422
    assert [p for p, _ in e.value.errors] == ["/a/quaternions/17"]


def test_float32_and_fortran_arrays_are_sent_as_they_are(npy_client: Client) -> None:
    q = R.random(50, random_state=5).as_quat(scalar_first=True)
    f32 = q.astype(np.float32)
    fortran = np.asfortranarray(q)
    be = q.astype(">f8")
    ref = npy_client.distances(q, q[::-1].copy())["geodesic"]
    np.testing.assert_array_equal(npy_client.distances(fortran, q[::-1].copy())["geodesic"], ref)
    np.testing.assert_array_equal(npy_client.distances(be, q[::-1].copy())["geodesic"], ref)
    np.testing.assert_allclose(npy_client.distances(f32, q[::-1].copy())["geodesic"], ref,
                               atol=1e-6)


def test_npz_arrays_are_writable_views(npy_client: Client) -> None:
    d = npy_client.distances(rots(1, 100), rots(2, 100), metrics=["geodesic", "frobenius"])
    g, f = d["geodesic"], d["frobenius"]
    assert g.flags.writeable and f.flags.writeable
    # both members are views of the one buffer the answer was received into (no copies)
    def root(a: Any) -> Any:
        while isinstance(a, np.ndarray):
            a = a.base
        return a

    assert isinstance(root(g), memoryview) and isinstance(root(f), memoryview)
    assert isinstance(root(g).obj, bytearray) and root(g).obj is root(f).obj
    g *= 2   # works in place


def test_json_parser_reads_short_decimals_exactly(url: str) -> None:
    """Why the inputs above are rounded: 13-digit decimals come back bit for bit (the levels
    of an iso-error answer echo the request's)."""
    levels = rounded(np.random.default_rng(1).uniform(0.1, 3.0, size=100))
    body = json.dumps({"theta0": 1.0, "levels": levels.tolist(), "deviation": {"steps": 3},
                       "difference": {"steps": 3}}).encode()
    req = urllib.request.Request(url + "/v1/iso-error", data=body,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req) as r:
        echoed = np.array(json.loads(r.read())["levels"])
    np.testing.assert_array_equal(echoed, levels)
