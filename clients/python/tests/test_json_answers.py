"""Every method against the JSON answer of the same request, sent by the standard library:
the client's fields are the answer's values at their places (nothing dropped, renamed or
reordered), whichever transport the client used."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from conftest import REPO, raw_post, rounded
from rotation_service import Client

TRAJ = REPO / "tests" / "data" / "trajectories"


@pytest.fixture(scope="module", params=["json", "npy"])
def c(request: Any, url: str) -> Client:
    return Client(url, binary_threshold=0 if request.param == "npy" else 1 << 62)


def eq(ours: Any, theirs: Any) -> None:
    np.testing.assert_array_equal(np.asarray(ours, dtype=float),
                                  np.asarray(theirs, dtype=float))


Q1 = rounded(R.random(20, random_state=1).as_quat(scalar_first=True))
Q2 = rounded(R.random(20, random_state=2).as_quat(scalar_first=True))
PTS = rounded(np.random.default_rng(3).normal(size=(4, 10, 3)))
G = np.array([[0.0, -2, 0], [2, 0, 0], [0, 0, 0]])
CORR = {"points": [[0.75, 0.75], [-0.2, 0.4], [1, -1]],
        "points_prime": [[1, 1], [-0.25, 0.5], [2, -2]]}


def test_distances(c: Client, url: str) -> None:
    d = c.distances(Q1, Q2, metrics=["geodesic", "phi3"], summary=True)
    raw = raw_post(url, "/v1/distances", {"a": {"quaternions": Q1.tolist()},
                                          "b": {"quaternions": Q2.tolist()},
                                          "metrics": ["geodesic", "phi3"], "summary": True})
    assert set(d) == set(raw["distances"])
    for k in d:
        eq(d[k], raw["distances"][k])
    assert d.summary == raw["summary"]


def test_convert(c: Client, url: str) -> None:
    out = c.convert(Q1, to=["matrix", "axis_angle", "euler"], euler_sequence="zyz")
    raw = raw_post(url, "/v1/rotations/convert", {
        "rotations": {"quaternions": Q1.tolist()}, "to": ["matrix", "axis_angle", "euler"],
        "euler_sequence": "zyz"})
    eq(out["matrix"], raw["matrices"])
    eq(out["axis_angle"], raw["axis_angles"])
    eq(out["euler"], raw["euler"])


def test_mean(c: Client, url: str) -> None:
    m = c.mean(Q1, method="geodesic", spread=["geodesic", "phi2"])
    raw = raw_post(url, "/v1/rotations/mean", {"rotations": {"quaternions": Q1.tolist()},
                                               "method": "geodesic",
                                               "spread": ["geodesic", "phi2"]})
    eq(m.rotation, raw["mean"]["matrix"])
    eq(m.quaternion, raw["mean"]["quaternion"])
    assert (m.method, m.iterations, m.converged, m.unique, m.objective) == \
        (raw["method"], raw["iterations"], raw["converged"], raw["unique"], raw["objective"])
    assert m.spread == raw["spread"]


def test_mean_sets(c: Client, url: str) -> None:
    sets = np.stack([Q1[:10], Q2[:10]])
    m = c.mean(sets, weights=np.ones((2, 10)))
    raw = raw_post(url, "/v1/rotations/mean", {"problems": [
        {"rotations": {"quaternions": s.tolist()}, "weights": [1.0] * 10} for s in sets]})
    for i, r in enumerate(raw["results"]):
        eq(m.rotation[i], r["mean"]["matrix"])
        assert m.iterations[i] == r["iterations"]  # type: ignore[index]
        for metric, stats in r["spread"].items():
            for stat, v in stats.items():
                assert m.spread[metric][stat][i] == v  # type: ignore[index]


def test_fit(c: Client, url: str) -> None:
    f = c.fit(PTS[0], PTS[1], method="quaternion", scale=True, noise_sigma=0.1)
    raw = raw_post(url, "/v1/fit", {"source": PTS[0].tolist(), "target": PTS[1].tolist(),
                                    "method": "quaternion", "scale": True, "noise_sigma": 0.1})
    eq(f.rotation, raw["rotation"]["matrix"])
    eq(f.quaternion, raw["rotation"]["quaternion"])
    eq(f.translation, raw["translation"])
    eq(f.singular_values, raw["singular_values"])
    eq(f.covariance, raw["covariance"])
    assert (f.scale, f.rmsd, f.rank, f.unique, f.reflection_corrected, f.method,
            f.rms_angle) == (raw["scale"], raw["rmsd"], raw["rank"], raw["unique"],
                             raw["reflection_corrected"], raw["method"], raw["rms_angle"])


def test_fit_list(c: Client, url: str) -> None:
    w = np.ones((4, 10))
    w[3] = 0
    f = c.fit(PTS, PTS[::-1].copy(), weights=w)
    raw = raw_post(url, "/v1/fit", {"problems": [
        {"source": PTS[i].tolist(), "target": PTS[3 - i].tolist(), "weights": w[i].tolist()}
        for i in range(4)]})
    for i, r in enumerate(raw["results"]):
        if "error" in r:
            e = f.errors[i]
            assert e.status == r["error"]["status"] and e.title == r["error"]["title"]
            assert np.isnan(f.rotation[i]).all()
            continue
        eq(f.rotation[i], r["rotation"]["matrix"])
        eq(f.translation[i], r["translation"])  # type: ignore[index]
        assert f.rmsd[i] == r["rmsd"] and f.rank[i] == r["rank"]  # type: ignore[index]
    assert set(f.errors) == {i for i, r in enumerate(raw["results"]) if "error" in r}


def test_essential(c: Client, url: str) -> None:
    e = c.essential(G, correspondences=(CORR["points"], CORR["points_prime"]), tolerance=1e-8)
    raw = raw_post(url, "/v1/essential/decompose", {"matrix": G.tolist(),
                                                    "correspondences": CORR,
                                                    "tolerance": 1e-8})
    assert e.decomposable == raw["decomposable"] and e.residual == raw["residual"]
    eq(e.singular_values, raw["singular_values"])
    eq(e.solutions_translation, [s["translation"] for s in raw["solutions"]])
    eq(e.solutions_rotation, [s["rotation"]["matrix"] for s in raw["solutions"]])
    assert e.selected is not None
    eq(e.selected.translation, raw["selected"]["translation"])
    eq(e.selected.rotation, raw["selected"]["rotation"]["matrix"])
    assert (e.selected.points_in_front, e.selected.sign) == \
        (raw["selected"]["points_in_front"], raw["selected"]["sign"])


def test_covariance(c: Client, url: str) -> None:
    v = np.array([[0.244, -0.792, 0.559], [0.300, 0.636, 0.711], [-0.914, 0.030, 0.405]])
    cov = np.tile(np.eye(3) * 1e-5, (3, 1, 1))
    r = c.covariance(v, cov, weights=[1.0, 2.0, 1.0])
    raw = raw_post(url, "/v1/covariance", {"vectors": v.tolist(), "covariances": cov.tolist(),
                                           "weights": [1, 2, 1]})
    eq(r.rotation, raw["rotation"]["matrix"])
    eq(r.covariance, raw["covariance"])
    eq(r.principal_axis, raw["principal_axis"])
    eq(r.weights, raw["weights"])
    eq(r.discrepancies, raw["discrepancies"])
    assert (r.rms_angle, r.principal_rms) == (raw["rms_angle"], raw["principal_rms"])


def test_iso_error(c: Client, url: str) -> None:
    r = c.iso_error(30, degrees=True, deviation={"steps": 9}, difference={"steps": 7})
    raw = raw_post(url, "/v1/iso-error", {"theta0": 30, "degrees": True,
                                          "deviation": {"steps": 9},
                                          "difference": {"steps": 7}})
    eq(r.deviation, raw["deviation"])
    eq(r.difference, raw["difference"])
    eq(r.values, raw["values"])
    eq(r.levels, raw["levels"])
    assert [(x.level, x.points.tolist(), x.closed) for x in r.contours] == \
        [(x["level"], x["points"], x["closed"]) for x in raw["contours"]]


@pytest.mark.parametrize("kind", ["ape", "rpe"])
def test_trajectories(c: Client, url: str, kind: str) -> None:
    ref, est = TRAJ / "synth_tum_reference.txt", TRAJ / "synth_tum_estimate.txt"
    opts: dict[str, Any] = {"alignment": "se3", "errors": ["translation", "geodesic"]}
    if kind == "rpe":
        opts.update(delta=5, delta_unit="frames", all_pairs=True)
    r = (c.ape if kind == "ape" else c.rpe)(ref, est, **opts)
    raw = raw_post(url, f"/v1/trajectories/{kind}", {
        "reference": {"text": ref.read_text(), "filename": ref.name},
        "estimate": {"text": est.read_text(), "filename": est.name}, **opts})
    assert r.count == raw["count"] and r.association == raw["association"]
    eq(r.timestamps, raw["timestamps"])
    assert set(r.errors) == set(raw["errors"])
    for k in r.errors:
        eq(r.errors[k], raw["errors"][k])
    assert r.statistics == raw["statistics"]
    assert r.alignment is not None
    eq(r.alignment.rotation, raw["alignment"]["rotation"]["matrix"])
    eq(r.alignment.translation, raw["alignment"]["translation"])
    assert r.alignment.scale == raw["alignment"]["scale"]
    if kind == "rpe":
        assert r.pairs is not None and r.pairs.tolist() == raw["pairs"]
    else:
        assert r.pairs is None
