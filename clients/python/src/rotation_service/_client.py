"""The client: one method per POST endpoint, options as the contract names them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal, Union

import numpy as np
from numpy.typing import ArrayLike

from ._answer import Answer
from ._npy import wire_array
from ._request import Stacked
from ._results import (
    CovarianceResult,
    Distances,
    EssentialResult,
    FitResult,
    FloatArray,
    IsoErrorResult,
    MeanResult,
    TrajectoryResult,
    conversions,
)
from ._rotations import Rotations, batch_array, rotation_batch
from ._trajectory import Trajectory, trajectory_input
from ._transport import Transport

Metrics = Union[str, Sequence[str], None]
AxisSpec = Union[Mapping[str, float], Sequence[float], None]


def _options(**values: Any) -> dict[str, Any]:
    """The options that were given (None means: the service's default)."""
    return {k: v for k, v in values.items() if v is not None}


def _metrics(metrics: Metrics) -> Any:
    return metrics if metrics is None or isinstance(metrics, str) else list(metrics)


def _axis(spec: AxisSpec) -> dict[str, Any] | None:
    """An iso-error axis from ``{"min", "max", "steps"}`` or ``(min, max[, steps])``."""
    if spec is None:
        return None
    if isinstance(spec, Mapping):
        return dict(spec)
    values = list(spec)
    out: dict[str, Any] = {"min": float(values[0]), "max": float(values[1])}
    if len(values) > 2:
        out["steps"] = int(values[2])
    return out


class Client:
    """A client of the rotation service.

    Arrays go as JSON below ``binary_threshold`` bytes of array data per request and as NPY
    parts of ``multipart/form-data`` with an NPZ answer from it (also when an array holds NaN
    or infinity, which JSON cannot carry: the service then answers its 422). Answers are the
    same arrays either way. Every problem+json answer raises :class:`ProblemError`; 429 and 503
    are retried after their ``Retry-After`` up to ``retries`` times; connection errors are
    urllib3's, raised as they come.
    """

    def __init__(self, url: str = "http://127.0.0.1:8080", api_key: str | None = None,
                 timeout: float = 60.0, retries: int = 3,
                 binary_threshold: int = 1 << 20) -> None:
        self.url = url.rstrip("/")
        self._transport = Transport(self.url, api_key, timeout, retries, binary_threshold)

    def close(self) -> None:
        """Closes the pooled connections."""
        self._transport.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def last_transport(self) -> tuple[str, str]:
        """How the last POST went: request ``"json"``/``"npy"``, answer ``"json"``/``"npz"``/
        ``"svg"``."""
        return self._transport.last

    # -- the generic call every method is made of ------------------------------------------

    def post(self, path: str, request: dict[str, Any], answer_values: int = 0) -> Answer:
        """POST a request tree: the contract's JSON request with ndarrays where its arrays
        go, and :class:`~rotation_service._request.Stacked` for a list of same-size problems.
        ``answer_values`` (about how many numbers the answer holds) lets a small request ask
        for an NPZ answer when the answer is large. For endpoints this client has no method
        for yet."""
        answer = self._transport.post(path, request, "data", answer_values)
        assert isinstance(answer, Answer)
        return answer

    def post_svg(self, path: str, request: dict[str, Any]) -> bytes:
        """POST a request tree asking for ``image/svg+xml``; the SVG document's bytes."""
        answer = self._transport.post(path, request, "svg")
        assert isinstance(answer, bytes)
        return answer

    def get(self, path: str) -> Any:
        """GET a JSON document (``/v1/distances/metrics``, ``/healthz``, ``/openapi.json``)."""
        return self._transport.get(path)

    # -- Huynh 2009 ------------------------------------------------------------------------

    def distances(self, a: Rotations, b: Rotations, metrics: Metrics = None,
                  pairing: Literal["elementwise", "cross"] | None = None,
                  euler_sequence: str | None = None, degrees: bool = False,
                  summary: bool | None = None) -> Distances:
        """Φ(a[i], b[i]) per metric (name, alias, list or ``"all"``; default geodesic):
        ``{metric: (N,)}``, or ``(len(a), len(b))`` with ``pairing="cross"``."""
        ra, rb = rotation_batch(a, degrees), rotation_batch(b, degrees)
        request = {"a": ra, "b": rb, **_options(
            metrics=_metrics(metrics), pairing=pairing, euler_sequence=euler_sequence,
            degrees=degrees or None, summary=summary)}
        na, nb = len(batch_array(ra)[1]), len(batch_array(rb)[1])
        values = na * nb if pairing == "cross" else max(na, nb)
        count = 6 if metrics == "all" else (1 if metrics is None or isinstance(metrics, str)
                                            else len(metrics))
        return Distances.from_answer(self.post("/v1/distances", request, values * count))

    def metrics(self) -> Any:
        """The metric catalog (Huynh Table 1)."""
        return self.get("/v1/distances/metrics")

    def convert(self, rotations: Rotations, to: str | Sequence[str] | None = None,
                euler_sequence: str | None = None, scalar_last: bool | None = None,
                degrees: bool = False) -> dict[str, FloatArray]:
        """``rotations`` in the representations ``to`` (``quaternion``, ``matrix``,
        ``rotation_vector``, ``axis_angle``, ``euler``): ``{name: array}`` of (N, …)."""
        batch = rotation_batch(rotations, degrees)
        request = {"rotations": batch, **_options(
            to=_metrics(to), euler_sequence=euler_sequence, scalar_last=scalar_last,
            degrees=degrees or None)}
        n = len(batch_array(batch)[1])
        return conversions(self.post("/v1/rotations/convert", request, 20 * n))

    def iso_error(self, theta0: float, deviation: AxisSpec = None, difference: AxisSpec = None,
                  levels: ArrayLike | None = None, degrees: bool = False) -> IsoErrorResult:
        """Φ6 over axis deviation × angle difference around θ0 (Huynh §5.1)."""
        return IsoErrorResult.from_answer(self.post(
            "/v1/iso-error", self._iso_request(theta0, deviation, difference, levels, degrees)))

    def iso_error_svg(self, theta0: float, deviation: AxisSpec = None,
                      difference: AxisSpec = None, levels: ArrayLike | None = None,
                      degrees: bool = False) -> bytes:
        """The iso-error contour plot as SVG bytes."""
        return self.post_svg(
            "/v1/iso-error/svg",
            self._iso_request(theta0, deviation, difference, levels, degrees))

    @staticmethod
    def _iso_request(theta0: float, deviation: AxisSpec, difference: AxisSpec,
                     levels: ArrayLike | None, degrees: bool) -> dict[str, Any]:
        return {"theta0": float(theta0), **_options(
            deviation=_axis(deviation), difference=_axis(difference),
            levels=None if levels is None else [float(x) for x in np.ravel(levels)],
            degrees=degrees or None)}

    def mean(self, rotations: Rotations, weights: ArrayLike | None = None,
             method: str | None = None, spread: Metrics = None,
             euler_sequence: str | None = None, degrees: bool = False) -> MeanResult:
        """The chordal (default) or geodesic mean, or a median, of a weighted set.

        Rotations with one more leading axis ((P, N, 4) quaternions, (P, N, 3, 3) matrices,
        a wrapper of such) are P sets: the result's fields are then stacked on that axis."""
        batch = rotation_batch(rotations, degrees, sets=None)
        key, arr = batch_array(batch)
        sets = arr.ndim == (4 if key == "matrices" else 3)
        options = _options(method=method, spread=_metrics(spread),
                           euler_sequence=euler_sequence, degrees=degrees or None)
        if isinstance(options.get("spread"), str):
            options["spread"] = [options["spread"]]
        if not sets:
            request: dict[str, Any] = {"rotations": batch, **options}
            if weights is not None:
                request["weights"] = wire_array(weights)
            return MeanResult.from_answer(self.post("/v1/rotations/mean", request), False)
        fields: dict[str, Any] = {"rotations": batch, **options}
        if weights is not None:
            fields["weights"] = wire_array(weights)
        answer = self.post("/v1/rotations/mean", {"problems": Stacked(fields, len(arr))},
                           10 * len(arr))
        return MeanResult.from_answer(answer, True)

    # -- Kanatani 1994 ---------------------------------------------------------------------

    def fit(self, source: ArrayLike | None = None, target: ArrayLike | None = None,
            weights: ArrayLike | None = None, method: str | None = None,
            scale: bool | None = None, translation: bool | None = None,
            covariances: ArrayLike | None = None, noise_sigma: float | None = None,
            degrees: bool = False, correlation: ArrayLike | None = None) -> FitResult:
        """The rotation (and translation, scale) mapping ``source`` onto ``target``:
        target ≈ s R source + t. (N, 3) points give one result; (P, N, 3) give P problems,
        answered stacked, a failed one NaN with its problem in ``errors``. Or ``correlation``
        K (3, 3) or (P, 3, 3) instead of points."""
        options = _options(method=method, scale=scale, translation=translation,
                           noise_sigma=noise_sigma, degrees=degrees or None)
        fields: dict[str, Any] = {}
        if correlation is not None:
            fields["correlation"] = main = wire_array(correlation)
        elif source is None or target is None:
            raise ValueError("fit needs source and target, or correlation")
        else:
            fields["source"] = main = wire_array(source)
            fields["target"] = wire_array(target)
        if weights is not None:
            fields["weights"] = wire_array(weights)
        if covariances is not None:
            fields["covariances"] = wire_array(covariances)
        if main.ndim == 2:
            return FitResult.from_answer(self.post("/v1/fit", {**fields, **options}), False)
        answer = self.post("/v1/fit", {"problems": Stacked({**fields, **options}, len(main))},
                           20 * len(main))
        return FitResult.from_answer(answer, True)

    def essential(self, matrices: ArrayLike,
                  correspondences: tuple[ArrayLike, ArrayLike] | Mapping[str, ArrayLike]
                  | None = None,
                  normalize: bool | None = None, tolerance: float | None = None
                  ) -> EssentialResult:
        """G = h × R decomposed (Kanatani §III–IV): a (3, 3) matrix gives one result,
        (P, 3, 3) a stacked one. ``correspondences`` (points, points_prime), each (M, 2),
        select the physical solution for every matrix."""
        g = wire_array(matrices)
        request: dict[str, Any] = _options(normalize=normalize, tolerance=tolerance)
        if correspondences is not None:
            if isinstance(correspondences, Mapping):
                pts, prime = correspondences["points"], correspondences["points_prime"]
            else:
                pts, prime = correspondences
            request["correspondences"] = {"points": wire_array(pts),
                                          "points_prime": wire_array(prime)}
        if g.ndim == 2:
            request["matrix"] = g
            return EssentialResult.from_answer(self.post("/v1/essential/decompose", request),
                                               False)
        request["matrices"] = g
        answer = self.post("/v1/essential/decompose", request, 60 * len(g))
        return EssentialResult.from_answer(answer, True)

    def covariance(self, vectors: ArrayLike, covariances: ArrayLike,
                   weights: ArrayLike | None = None, degrees: bool = False
                   ) -> CovarianceResult:
        """The frame best fitting three vectors and V[R] (Kanatani §V): vectors (3, 3) and
        covariances (3, 3, 3) give one result, (P, 3, 3) and (P, 3, 3, 3) P frames."""
        fields: dict[str, Any] = {"vectors": wire_array(vectors),
                                  "covariances": wire_array(covariances)}
        if weights is not None:
            fields["weights"] = wire_array(weights)
        options = _options(degrees=degrees or None)
        if fields["vectors"].ndim == 2:
            return CovarianceResult.from_answer(
                self.post("/v1/covariance", {**fields, **options}), False)
        count = len(fields["vectors"])
        answer = self.post("/v1/covariance", {"frames": Stacked(fields, count), **options},
                           30 * count)
        return CovarianceResult.from_answer(answer, True)

    # -- evo's trajectories ----------------------------------------------------------------

    def _trajectory_request(self, reference: Trajectory, estimate: Trajectory,
                            format: str | None, degrees: bool, options: dict[str, Any]
                            ) -> dict[str, Any]:
        return {"reference": trajectory_input(reference, format, degrees),
                "estimate": trajectory_input(estimate, format, degrees),
                **_options(degrees=degrees or None), **options}

    def ape(self, reference: Trajectory, estimate: Trajectory, alignment: str | None = None,
            errors: Sequence[str] | None = None, association: Mapping[str, Any] | None = None,
            align_poses: int | None = None, orientation_weight: float | None = None,
            euler_sequence: str | None = None, degrees: bool = False,
            format: str | None = None) -> TrajectoryResult:
        """evo's APE of ``estimate`` against ``reference`` (paths or dicts of arrays)."""
        request = self._trajectory_request(reference, estimate, format, degrees, _options(
            alignment=alignment, errors=None if errors is None else list(errors),
            association=None if association is None else dict(association),
            align_poses=align_poses, orientation_weight=orientation_weight,
            euler_sequence=euler_sequence))
        return TrajectoryResult.from_answer(self.post("/v1/trajectories/ape", request))

    def ape_svg(self, reference: Trajectory, estimate: Trajectory, **options: Any) -> bytes:
        """The APE plot (``evo_ape --plot``) as SVG bytes; the options of :meth:`ape`."""
        format, degrees = options.pop("format", None), options.pop("degrees", False)
        if "errors" in options and options["errors"] is not None:
            options["errors"] = list(options["errors"])
        request = self._trajectory_request(reference, estimate, format, degrees,
                                           _options(**options))
        return self.post_svg("/v1/trajectories/ape", request)

    def rpe(self, reference: Trajectory, estimate: Trajectory, delta: float | None = None,
            delta_unit: str | None = None, all_pairs: bool | None = None,
            tolerance: float | None = None, alignment: str | None = None,
            errors: Sequence[str] | None = None, association: Mapping[str, Any] | None = None,
            align_poses: int | None = None, orientation_weight: float | None = None,
            euler_sequence: str | None = None, degrees: bool = False,
            format: str | None = None) -> TrajectoryResult:
        """evo's RPE over pose pairs δ apart (``delta_unit`` frames, meters, radians, degrees)."""
        request = self._trajectory_request(reference, estimate, format, degrees, _options(
            delta=delta, delta_unit=delta_unit, all_pairs=all_pairs, tolerance=tolerance,
            alignment=alignment, errors=None if errors is None else list(errors),
            association=None if association is None else dict(association),
            align_poses=align_poses, orientation_weight=orientation_weight,
            euler_sequence=euler_sequence))
        return TrajectoryResult.from_answer(self.post("/v1/trajectories/rpe", request))

    def rpe_svg(self, reference: Trajectory, estimate: Trajectory, **options: Any) -> bytes:
        """The RPE plot as SVG bytes; the options of :meth:`rpe`."""
        format, degrees = options.pop("format", None), options.pop("degrees", False)
        if "errors" in options and options["errors"] is not None:
            options["errors"] = list(options["errors"])
        request = self._trajectory_request(reference, estimate, format, degrees,
                                           _options(**options))
        return self.post_svg("/v1/trajectories/rpe", request)

