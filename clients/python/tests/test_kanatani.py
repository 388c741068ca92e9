"""Fitting, essential matrices and covariances against numpy references (Kabsch/Umeyama in
numpy, G = [h]× R built in numpy, Kanatani 1994's printed example eqs 65–67)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation as R

from rotation_service import Client


def umeyama(src: np.ndarray, dst: np.ndarray, w: np.ndarray | None = None,
            scale: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """Weighted Kabsch/Umeyama in numpy: dst ≈ s R src + t."""
    w = np.ones(len(src)) if w is None else w
    w = w / w.sum()
    ms, md = w @ src, w @ dst
    xs, xd = src - ms, dst - md
    k = (xd * w[:, None]).T @ xs
    u, sv, vt = np.linalg.svd(k)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rot = u @ d @ vt
    s = float(np.trace(np.diag(sv) @ d) / (w @ np.sum(xs**2, axis=1))) if scale else 1.0
    return rot, md - s * rot @ ms, s


def problem(seed: int, n: int = 20, noise: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    src = rng.normal(size=(n, 3))
    rot = R.random(random_state=seed).as_matrix()
    dst = 1.7 * src @ rot.T + rng.normal(size=3) + noise * rng.normal(size=(n, 3))
    return src, dst


def test_fit_matches_numpy_umeyama(client: Client) -> None:
    src, dst = problem(1)
    w = np.random.default_rng(2).uniform(0.5, 2, size=len(src))
    f = client.fit(src, dst, weights=w, scale=True)
    rot, t, s = umeyama(src, dst, w, scale=True)
    np.testing.assert_allclose(f.rotation, rot, atol=1e-12)
    np.testing.assert_allclose(f.translation, t, atol=1e-12)
    assert isinstance(f.scale, float) and abs(f.scale - s) < 1e-12
    res = dst - (s * src @ rot.T + t)
    assert f.rmsd is not None
    np.testing.assert_allclose(f.rmsd, np.sqrt(np.sum(w * np.sum(res**2, axis=1)) / w.sum()),
                               rtol=1e-9)
    assert f.rank == 3 and f.unique is True and f.reflection_corrected is False
    assert f.method == "svd" and f.errors == {}
    np.testing.assert_allclose(f.quaternion,
                               R.from_matrix(rot).as_quat(canonical=True, scalar_first=True),
                               atol=1e-12)


def test_fit_methods_agree(client: Client) -> None:
    src, dst = problem(3)
    rots = [client.fit(src, dst, method=m).rotation for m in ("svd", "polar", "quaternion")]
    for r in rots[1:]:
        np.testing.assert_allclose(r, rots[0], atol=1e-10)


def test_fit_batch_stacks_and_keeps_failed_items(client: Client) -> None:
    probs = [problem(10 + i, n=12) for i in range(5)]
    src = np.stack([p[0] for p in probs])
    dst = np.stack([p[1] for p in probs])
    w = np.ones((5, 12))
    w[2] = 0.0   # all weights zero: that problem fails alone
    f = client.fit(src, dst, weights=w)
    assert f.rotation.shape == (5, 3, 3) and f.translation is not None
    assert f.translation.shape == (5, 3)
    assert set(f.errors) == {2}
    e = f.errors[2]
    assert e.status == 422 and any(p.startswith("/problems/2") for p, _ in e.errors)
    assert np.isnan(f.rotation[2]).all() and np.isnan(f.rmsd[2])  # type: ignore[index]
    for i in (0, 1, 3, 4):
        rot, t, _ = umeyama(src[i], dst[i])
        np.testing.assert_allclose(f.rotation[i], rot, atol=1e-12)
        np.testing.assert_allclose(f.translation[i], t, atol=1e-12)
    assert f.method == ["svd", "svd", None, "svd", "svd"]


def test_collinear_fit_is_not_unique(client: Client) -> None:
    src = np.array([[0.0, 0, 0], [1, 1, 1], [2, 2, 2]])
    dst = np.array([[0.0, 0, 0], [1, -1, 1], [2, -2, 2]])
    f = client.fit(src, dst)
    assert f.unique is False and f.rank == 1 and isinstance(f.reason, str)
    assert f.non_unique["kind"] == "any_rotation_about"
    np.testing.assert_allclose(np.abs(f.non_unique["axis"]), np.full(3, 3**-0.5), atol=1e-12)
    np.testing.assert_allclose(f.rotation @ src.T, dst.T, atol=1e-12)


def test_correlation_fit(client: Client) -> None:
    k = R.from_rotvec([0, 0, 0.7]).as_matrix()
    f = client.fit(correlation=k)
    np.testing.assert_allclose(f.rotation, k, atol=1e-12)
    assert f.translation is None and f.scale is None and f.rmsd is None


def test_fit_noise_gives_covariance(client: Client) -> None:
    src = np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]])
    dst = np.array([[1.0, 2, 3], [1, 3, 3], [-1, 2, 3], [1, 2, 6]])
    f = client.fit(src, dst, noise_sigma=0.01, degrees=True)
    assert f.covariance is not None and f.covariance.shape == (3, 3)
    np.testing.assert_allclose(f.covariance, f.covariance.T, atol=1e-18)
    assert f.rms_angle is not None
    np.testing.assert_allclose(f.rms_angle, np.degrees(np.sqrt(np.trace(f.covariance))),
                               rtol=1e-12)


def skew(h: np.ndarray) -> np.ndarray:
    return np.array([[0, -h[2], h[1]], [h[2], 0, -h[0]], [-h[1], h[0], 0]])


def test_essential_recovers_h_and_r(client: Client) -> None:
    rng = np.random.default_rng(20)
    h = rng.normal(size=3)
    h /= np.linalg.norm(h)
    rot = R.random(random_state=21).as_matrix()
    e = client.essential(3.0 * skew(h) @ rot)
    assert e.decomposable is True and e.residual < 1e-12
    assert e.solutions_translation.shape == (2, 3) and e.solutions_rotation.shape == (2, 3, 3)
    k = int(np.argmax(np.abs(h)))
    want_h = h if h[k] > 0 else -h
    np.testing.assert_allclose(e.solutions_translation[0], want_h, atol=1e-12)
    np.testing.assert_allclose(e.solutions_translation[1], -want_h, atol=1e-12)
    for i in range(2):   # both of the twisted pair decompose G up to its sign
        g = skew(e.solutions_translation[i]) @ e.solutions_rotation[i]
        g0 = skew(h) @ rot
        assert min(np.abs(g - g0).max(), np.abs(g + g0).max()) < 1e-12
    assert e.selected is None


def test_essential_selects_with_correspondences(client: Client) -> None:
    g = np.array([[0.0, -2, 0], [2, 0, 0], [0, 0, 0]])
    pts = np.array([[0.75, 0.75], [-0.2, 0.4], [1, -1]])
    prime = np.array([[1.0, 1], [-0.25, 0.5], [2, -2]])
    e = client.essential(g, correspondences=(pts, prime))
    assert e.selected is not None
    np.testing.assert_allclose(e.selected.translation, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(e.selected.rotation, np.eye(3), atol=1e-12)
    assert e.selected.points_in_front == 3 and e.selected.sign == 1


def test_essential_batch_with_a_bad_matrix(client: Client) -> None:
    gs = np.stack([skew(np.array([0, 0, 1.0])) @ R.random(random_state=i).as_matrix()
                   for i in range(4)])
    gs[1] = 0.0
    e = client.essential(gs)
    assert e.solutions_rotation.shape == (4, 2, 3, 3)
    assert set(e.errors) == {1} and e.errors[1].status == 422
    assert np.isnan(e.solutions_rotation[1]).all()
    assert e.decomposable.tolist() == [True, False, True, True]  # type: ignore[union-attr]


KANATANI_V = np.array([[0.244, -0.792, 0.559], [0.300, 0.636, 0.711], [-0.914, 0.030, 0.405]])
KANATANI_C = np.array([
    [[0.402e-5, -1.114e-5, -1.755e-5], [-1.114e-5, 3.790e-5, 5.857e-5],
     [-1.755e-5, 5.857e-5, 9.070e-5]],
    [[0.887e-5, 1.681e-5, -1.878e-5], [1.681e-5, 3.505e-5, -3.845e-5],
     [-1.878e-5, -3.845e-5, 4.231e-5]],
    [[1.241e-5, 0.019e-5, 2.794e-5], [0.019e-5, 0.023e-5, 0.041e-5],
     [2.794e-5, 0.041e-5, 6.292e-5]],
])
#: Kanatani 1994 eq 67, printed to three decimals.
KANATANI_R = np.array([[0.239, 0.319, -0.917], [-0.780, 0.626, 0.015], [0.579, 0.712, 0.398]])


def test_covariance_reproduces_kanatanis_example(client: Client) -> None:
    c = client.covariance(KANATANI_V, KANATANI_C, degrees=True)
    np.testing.assert_allclose(c.rotation, KANATANI_R, atol=1e-3)
    assert abs(c.rms_angle - 0.49) < 0.005                       # eq 66: 0.49°
    np.testing.assert_allclose(c.discrepancies, [1.35, 1.25, 0.97], atol=0.01)
    np.testing.assert_allclose(c.weights.sum(), 1.0, atol=1e-12)
    w, v = np.linalg.eigh(c.covariance)
    np.testing.assert_allclose(np.abs(c.principal_axis), np.abs(v[:, -1]), atol=1e-9)
    np.testing.assert_allclose(c.principal_rms, np.degrees(np.sqrt(w[-1])), rtol=1e-9)


def test_covariance_frames(client: Client) -> None:
    vs = np.stack([KANATANI_V, KANATANI_V, KANATANI_V])
    cs = np.stack([KANATANI_C, KANATANI_C, KANATANI_C])
    cs[1, 0] = -np.eye(3)     # not positive semi-definite: that frame fails alone
    c = client.covariance(vs, cs)
    assert c.rotation.shape == (3, 3, 3) and set(c.errors) == {1}
    assert np.isnan(c.covariance[1]).all()
    np.testing.assert_array_equal(c.rotation[0], c.rotation[2])
