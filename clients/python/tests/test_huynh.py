"""Distances, conversions, means and iso-error contours against scipy and numpy references
(scipy's Rotation, numpy's Huynh 2009 formulas; versions: whatever the venv has, printed by
pytest's header)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from rotation_service import AxisAngles, Client, Euler, Matrices, Quaternions, RotationVectors

N = 200


def pair(seed: int = 1, n: int = N) -> tuple[R, R]:
    return R.random(n, random_state=seed), R.random(n, random_state=seed + 100)


def huynh(a: R, b: R) -> dict[str, np.ndarray]:
    """Huynh 2009 eqs 17–23 in numpy (Φ1 on scipy's ZYX Euler angles)."""
    qa, qb = a.as_quat(), b.as_quat()
    dot = np.abs(np.sum(qa * qb, axis=1)).clip(0, 1)
    ea, eb = a.as_euler("ZYX"), b.as_euler("ZYX")
    ra, rb = a.as_matrix(), b.as_matrix()
    rel = np.einsum("nij,nkj->nik", ra, rb)
    diff = np.abs(ea - eb)
    diff[:, [0, 2]] = np.minimum(diff[:, [0, 2]], 2 * np.pi - diff[:, [0, 2]])  # eq 17's d(·,·)
    return {
        "euler": np.linalg.norm(diff, axis=1),
        "quaternion_difference": np.minimum(np.linalg.norm(qa - qb, axis=1),
                                            np.linalg.norm(qa + qb, axis=1)),
        "quaternion_angle": np.arccos(dot),
        "quaternion_inner": 1 - dot,
        "frobenius": np.linalg.norm(np.eye(3) - rel, axis=(1, 2)),
        "geodesic": (a.inv() * b).magnitude(),
    }


def test_geodesic_matches_scipy(client: Client) -> None:
    a, b = pair()
    d = client.distances(a, b, metrics="geodesic")
    assert set(d) == {"geodesic"} and d["geodesic"].shape == (N,)
    np.testing.assert_allclose(d["geodesic"], (a.inv() * b).magnitude(), rtol=0, atol=1e-12)


def test_all_metrics_match_huynh_formulas(client: Client) -> None:
    a, b = pair(2)
    d = client.distances(a, b, metrics="all", euler_sequence="ZYX")
    want = huynh(a, b)
    assert set(d) == set(want)
    for name, values in want.items():
        # Φ1: Euler angles in scipy's canonical domain, first and third angles compared
        # modulo 2π as eq 17 says.
        np.testing.assert_allclose(d[name], values, rtol=0, atol=1e-9, err_msg=name)


def test_aliases_answer_under_canonical_names(client: Client) -> None:
    a, b = pair(3, 5)
    d = client.distances(a, b, metrics=["phi6", "phi2"])
    assert set(d) == {"geodesic", "quaternion_difference"}


def test_cross_pairing_shape_and_values(client: Client) -> None:
    a, b = pair(4, 7)
    b = b[:5]
    d = client.distances(a, b, pairing="cross")
    assert d["geodesic"].shape == (7, 5)
    want = np.array([[(a[i].inv() * b[j]).magnitude() for j in range(5)] for i in range(7)])
    np.testing.assert_allclose(d["geodesic"], want, atol=1e-12)


def test_degrees_and_summary(client: Client) -> None:
    a, b = pair(5)
    d = client.distances(a, b, degrees=True, summary=True)
    ref = np.degrees((a.inv() * b).magnitude())
    np.testing.assert_allclose(d["geodesic"], ref, atol=1e-9)
    s = d.summary
    assert s is not None
    g = s["geodesic"]
    assert g["count"] == N
    np.testing.assert_allclose([g["mean"], g["median"], g["std"], g["min"], g["max"]],
                               [ref.mean(), np.median(ref), ref.std(), ref.min(), ref.max()],
                               atol=1e-9)
    np.testing.assert_allclose(g["rmse"], np.sqrt(np.mean(ref**2)), atol=1e-9)


def test_every_input_kind_reads_the_same_rotations(client: Client) -> None:
    a, b = pair(6, 50)
    ref = (a.inv() * b).magnitude()
    kinds = [
        a,
        a.as_quat(scalar_first=True),
        a.as_matrix(),
        Quaternions(a.as_quat(), scalar_last=True),
        Matrices(a.as_matrix()),
        Euler(a.as_euler("ZYX", degrees=True), "ZYX", degrees=True),
        Euler(a.as_euler("xyz"), "xyz"),
        RotationVectors(a.as_rotvec()),
        RotationVectors(a.as_rotvec(degrees=True), degrees=True),
        AxisAngles(np.hstack([a.as_rotvec() / np.linalg.norm(a.as_rotvec(), axis=1)[:, None],
                              np.linalg.norm(a.as_rotvec(), axis=1)[:, None]])),
        np.asarray(a.as_quat(scalar_first=True), dtype=np.float32),
    ]
    for i, kind in enumerate(kinds):
        tol = 1e-6 if i == len(kinds) - 1 else 1e-9
        got = client.distances(kind, b)["geodesic"]
        np.testing.assert_allclose(got, ref, atol=tol, err_msg=f"kind {i}")


def test_degrees_wrapper_under_a_degrees_request(client: Client) -> None:
    """A radian wrapper in a request answered in degrees is converted, not misread."""
    a, b = pair(7, 20)
    got = client.distances(RotationVectors(a.as_rotvec()), Euler(b.as_euler("ZYX"), "ZYX"),
                           degrees=True)["geodesic"]
    np.testing.assert_allclose(got, np.degrees((a.inv() * b).magnitude()), atol=1e-9)


def test_single_rotation_broadcasts(client: Client) -> None:
    a, b = pair(8, 30)
    got = client.distances(a[0].as_quat(scalar_first=True), b)["geodesic"]
    np.testing.assert_allclose(got, (a[0].inv() * b).magnitude(), atol=1e-12)


def test_bad_shape_is_a_value_error(client: Client) -> None:
    with pytest.raises(ValueError, match="RotationVectors"):
        client.distances(np.zeros((5, 3)), np.zeros((5, 3)))


def test_convert_matches_scipy(client: Client) -> None:
    a = R.random(N, random_state=9)
    out = client.convert(a, to=["quaternion", "matrix", "rotation_vector", "axis_angle",
                                "euler"], euler_sequence="ZYX")
    assert set(out) == {"quaternion", "matrix", "rotation_vector", "axis_angle", "euler"}
    q = a.as_quat(canonical=True, scalar_first=True)
    np.testing.assert_allclose(out["quaternion"], q, atol=1e-12)
    np.testing.assert_allclose(out["matrix"], a.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(out["rotation_vector"], a.as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(out["euler"], a.as_euler("ZYX"), atol=1e-9)
    aa = out["axis_angle"]
    np.testing.assert_allclose(aa[:, :3] * aa[:, 3:], a.as_rotvec(), atol=1e-12)


def test_convert_scalar_last_and_degrees(client: Client) -> None:
    a = R.random(10, random_state=10)
    out = client.convert(Euler(a.as_euler("zyx", degrees=True), "zyx", degrees=True),
                         to=["quaternion", "rotation_vector"], scalar_last=True, degrees=True)
    np.testing.assert_allclose(out["quaternion"], a.as_quat(canonical=True), atol=1e-12)
    np.testing.assert_allclose(out["rotation_vector"], a.as_rotvec(degrees=True), atol=1e-9)


def test_convert_default_representations(client: Client) -> None:
    out = client.convert(R.random(3, random_state=11))
    assert set(out) == {"quaternion", "matrix", "rotation_vector", "axis_angle"}


def test_chordal_mean_matches_scipy(client: Client) -> None:
    a = R.from_rotvec(np.random.default_rng(12).normal(scale=0.3, size=(100, 3)))
    w = np.random.default_rng(13).uniform(0.1, 2.0, size=100)
    m = client.mean(a, weights=w)
    ref = a.mean(weights=w)
    assert m.unique is True and m.method == "chordal"
    np.testing.assert_allclose(m.rotation, ref.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(m.quaternion, ref.as_quat(canonical=True, scalar_first=True),
                               atol=1e-12)
    spread = (a.inv() * ref).magnitude()
    np.testing.assert_allclose(m.spread["geodesic"]["max"], spread.max(), atol=1e-12)
    np.testing.assert_allclose(m.spread["geodesic"]["mean"], np.average(spread, weights=w),
                               atol=1e-12)


def test_geodesic_median_is_robust(client: Client) -> None:
    rv = np.array([[0.01, -0.005, 0.012], [0.02, 0, 0], [-0.02, 0, 0], [0, 0.02, 0],
                   [0, -0.02, 0], [0, 0, 0.02], [0, 0, -0.02], [0.015, 0.015, 0],
                   [-0.015, -0.015, 0], [0, 1.5, 2.0]])
    m = client.mean(RotationVectors(rv), method="geodesic_median", spread=["geodesic", "phi5"])
    assert m.method == "geodesic_median" and m.converged is True
    assert set(m.spread) == {"geodesic", "frobenius"}
    assert R.from_matrix(m.rotation).magnitude() < 0.01   # the outlier does not pull it
    c = client.mean(RotationVectors(rv))
    assert R.from_matrix(c.rotation).magnitude() > 0.05   # the chordal mean is pulled


def test_non_unique_mean(client: Client) -> None:
    m = client.mean(RotationVectors([[0, 0, 0], [np.pi, 0, 0]]))
    assert m.unique is False and isinstance(m.reason, str)
    assert isinstance(m.non_unique, dict) and "kind" in m.non_unique


def test_mean_of_sets_matches_scipy_per_set(client: Client) -> None:
    rng = np.random.default_rng(14)
    sets = [R.from_rotvec(rng.normal(scale=0.4, size=(8, 3))) for _ in range(6)]
    q = np.stack([s.as_quat(scalar_first=True) for s in sets])
    m = client.mean(q)
    assert m.rotation.shape == (6, 3, 3) and m.quaternion.shape == (6, 4)
    assert m.spread["geodesic"]["mean"].shape == (6,)
    for i, s in enumerate(sets):
        np.testing.assert_allclose(m.rotation[i], s.mean().as_matrix(), atol=1e-12)
    assert m.errors == {}


def test_iso_error_grid_matches_scipy(client: Client) -> None:
    """Huynh §5.1: Φ6 between Rot(u, θ0) and Rot(v, θ1) with ∠(u, v) = deviation."""
    res = client.iso_error(40, degrees=True, deviation=(0, 180, 7), difference=(-40, 140, 5),
                           levels=[30, 60])
    assert res.values.shape == (5, 7)
    np.testing.assert_array_equal(res.levels, [30.0, 60.0])
    u = np.array([0.0, 0.0, 1.0])
    for i, diff in enumerate(res.difference):
        for j, dev in enumerate(res.deviation):
            v = np.array([np.sin(np.radians(dev)), 0.0, np.cos(np.radians(dev))])
            r0 = R.from_rotvec(u * np.radians(40))
            r1 = R.from_rotvec(v * np.radians(40 + diff))
            want = np.degrees((r0.inv() * r1).magnitude())
            assert abs(res.values[i, j] - want) < 1e-9, (diff, dev)
    assert {c.level for c in res.contours} <= {30.0, 60.0} and res.contours
    assert all(c.points.ndim == 2 and c.points.shape[1] == 2 for c in res.contours)


def test_iso_error_svg(client: Client) -> None:
    svg = client.iso_error_svg(40, degrees=True, deviation=(0, 180, 19),
                               difference=(-40, 140, 19))
    assert svg.lstrip().startswith(b"<svg") and svg.rstrip().endswith(b"</svg>")


def test_metric_catalog(client: Client) -> None:
    catalog = client.metrics()
    text = str(catalog)
    assert all(name in text for name in ("geodesic", "frobenius", "quaternion_inner"))
