"""Typed results, each read from an :class:`Answer` the same way whatever the transport.

A result of one problem has arrays of the item's shape and Python scalars; a result of a list
of problems (``fit`` of (P, N, 3) arrays, ``essential`` of (P, 3, 3), ``mean`` of sets,
``covariance`` of frames) has the same fields stacked on a leading axis of P, NaN (or 0, false)
for the items that failed, whose problems are in ``errors`` by index.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np
from numpy.typing import NDArray

from ._answer import Answer
from ._errors import ProblemError

FloatArray = NDArray[np.float64]
Float = Union[float, FloatArray]
Int = Union[int, NDArray[np.int64]]
Bool = Union[bool, NDArray[np.bool_]]
Text = Union[str, None, list[Union[str, None]]]


class _Reader:
    """Reads the fields of one result, or of every result of the list at ``list_key``."""

    def __init__(self, answer: Answer, batched: bool, list_key: str = "results") -> None:
        self.answer = answer
        self.batched = batched
        self.list_key = list_key
        self.prefix = f"{list_key}." if batched else ""

    def array(self, name: str, shape: tuple[int, ...] = ()) -> FloatArray:
        return self.answer.array(self.prefix + name, np.float64, shape)

    def optional(self, name: str, shape: tuple[int, ...] = ()) -> FloatArray | None:
        return self.array(name, shape) if self.answer.has(self.prefix + name) else None

    def number(self, name: str) -> Float:
        arr = self.answer.array(self.prefix + name, np.float64)
        return arr if self.batched else float(arr)

    def optional_number(self, name: str) -> Float | None:
        return self.number(name) if self.answer.has(self.prefix + name) else None

    def integer(self, name: str) -> Int:
        arr = self.answer.array(self.prefix + name, np.int64)
        return arr if self.batched else int(arr)

    def boolean(self, name: str) -> Bool:
        arr = self.answer.array(self.prefix + name, np.bool_)
        return arr if self.batched else bool(arr)

    def text(self, name: str) -> Text:
        if not self.batched:
            value = self.answer.value(name)
            return value if isinstance(value, str) else None
        return [
            item.get(name) if isinstance(item, dict) and isinstance(item.get(name), str)
            else None
            for item in self.answer.value(self.list_key) or []
        ]

    def obj(self, name: str) -> Any:
        """A JSON object field with its arrays put back (one per item when batched)."""
        if not self.batched:
            return self.answer.tree(name)
        return [self.answer.tree(f"{self.list_key}.{i}.{name}")
                for i in range(self.answer.count(self.list_key))]

    def errors(self) -> dict[int, ProblemError]:
        return self.answer.item_errors(self.list_key) if self.batched else {}


class Distances(dict[str, FloatArray]):
    """``{metric: distances}``: (N,) elementwise, (len(a), len(b)) for a cross pairing.

    ``summary`` holds count, mean, rmse, median, std, min and max per metric when asked.
    """

    def __init__(self, values: dict[str, FloatArray],
                 summary: dict[str, dict[str, float]] | None = None) -> None:
        super().__init__(values)
        self.summary = summary

    @classmethod
    def from_answer(cls, answer: Answer) -> Distances:
        names = answer.children("distances")
        values = {name: answer.array(f"distances.{name}") for name in names}
        summary = answer.value("summary")
        return cls(values, summary if isinstance(summary, dict) else None)

    def __repr__(self) -> str:
        return f"Distances({dict.__repr__(self)}, summary={self.summary!r})"


_PLURAL = {
    "quaternion": "quaternions",
    "matrix": "matrices",
    "rotation_vector": "rotation_vectors",
    "axis_angle": "axis_angles",
    "euler": "euler",
}


def conversions(answer: Answer) -> dict[str, FloatArray]:
    """``{representation: array}`` keyed by the names of ``to`` (``quaternion``, ``matrix``,
    ``rotation_vector``, ``axis_angle``, ``euler``)."""
    present = set(answer.children(""))
    return {
        singular: answer.array(plural)
        for singular, plural in _PLURAL.items()
        if plural in present
    }


@dataclass(frozen=True)
class FitResult:
    """Kanatani §II: target ≈ scale · rotation · source + translation.

    Point fields (``translation``, ``scale``, ``rmsd``) are None for a correlation problem,
    ``covariance`` and ``rms_angle`` None without target noise.
    """

    rotation: FloatArray
    quaternion: FloatArray
    translation: FloatArray | None
    scale: Float | None
    rmsd: Float | None
    singular_values: FloatArray
    rank: Int
    unique: Bool
    reflection_corrected: Bool
    method: Text
    reason: Text
    non_unique: Any
    covariance: FloatArray | None
    rms_angle: Float | None
    errors: dict[int, ProblemError] = field(default_factory=dict)

    @classmethod
    def from_answer(cls, answer: Answer, batched: bool) -> FitResult:
        r = _Reader(answer, batched)
        return cls(
            rotation=r.array("rotation.matrix", (3, 3)),
            quaternion=r.array("rotation.quaternion", (4,)),
            translation=r.optional("translation", (3,)),
            scale=r.optional_number("scale"),
            rmsd=r.optional_number("rmsd"),
            singular_values=r.array("singular_values", (3,)),
            rank=r.integer("rank"),
            unique=r.boolean("unique"),
            reflection_corrected=r.boolean("reflection_corrected"),
            method=r.text("method"),
            reason=r.text("reason"),
            non_unique=r.obj("non_unique"),
            covariance=r.optional("covariance", (3, 3)),
            rms_angle=r.optional_number("rms_angle"),
            errors=r.errors(),
        )


@dataclass(frozen=True)
class MeanResult:
    """The mean (or median) of a weighted set: ``rotation`` (3, 3), canonical ``quaternion``.

    ``spread`` is ``{metric: {"mean", "rmse", "max"}}`` (arrays of P when batched).
    """

    rotation: FloatArray
    quaternion: FloatArray
    method: Text
    iterations: Int
    converged: Bool
    unique: Bool
    objective: Float | None
    spread: dict[str, dict[str, Float]]
    reason: Text
    non_unique: Any
    errors: dict[int, ProblemError] = field(default_factory=dict)

    @classmethod
    def from_answer(cls, answer: Answer, batched: bool) -> MeanResult:
        r = _Reader(answer, batched)
        spread_at = f"{r.prefix}spread"
        spread = {
            metric: {stat: r.number(f"spread.{metric}.{stat}")
                     for stat in answer.children(f"{spread_at}.{metric}")}
            for metric in answer.children(spread_at)
        }
        return cls(
            rotation=r.array("mean.matrix", (3, 3)),
            quaternion=r.array("mean.quaternion", (4,)),
            method=r.text("method"),
            iterations=r.integer("iterations"),
            converged=r.boolean("converged"),
            unique=r.boolean("unique"),
            objective=r.optional_number("objective"),
            spread=spread,
            reason=r.text("reason"),
            non_unique=r.obj("non_unique"),
            errors=r.errors(),
        )


@dataclass(frozen=True)
class Selected:
    """The physical solution chosen by the depth test (``sign`` −1 when it came from −G)."""

    translation: FloatArray
    rotation: FloatArray
    quaternion: FloatArray
    points_in_front: Int
    sign: Int


@dataclass(frozen=True)
class EssentialResult:
    """Kanatani §III–IV: ``solutions_*`` hold the twisted pair on their first (or second) axis."""

    decomposable: Bool
    singular_values: FloatArray
    residual: Float
    solutions_translation: FloatArray
    solutions_rotation: FloatArray
    solutions_quaternion: FloatArray
    selected: Selected | None
    errors: dict[int, ProblemError] = field(default_factory=dict)

    @classmethod
    def from_answer(cls, answer: Answer, batched: bool) -> EssentialResult:
        r = _Reader(answer, batched)
        selected = None
        if answer.has(f"{r.prefix}selected.translation"):
            selected = Selected(
                translation=r.array("selected.translation", (3,)),
                rotation=r.array("selected.rotation.matrix", (3, 3)),
                quaternion=r.array("selected.rotation.quaternion", (4,)),
                points_in_front=r.integer("selected.points_in_front"),
                sign=r.integer("selected.sign"),
            )
        return cls(
            decomposable=r.boolean("decomposable"),
            singular_values=r.array("singular_values", (3,)),
            residual=r.number("residual"),
            solutions_translation=r.array("solutions.translation", (3,)),
            solutions_rotation=r.array("solutions.rotation.matrix", (3, 3)),
            solutions_quaternion=r.array("solutions.rotation.quaternion", (4,)),
            selected=selected,
            errors=r.errors(),
        )


@dataclass(frozen=True)
class CovarianceResult:
    """Kanatani §V: the fitted frame and V[R] (rad²) of its small error rotation."""

    rotation: FloatArray
    quaternion: FloatArray
    covariance: FloatArray
    rms_angle: Float
    principal_axis: FloatArray
    principal_rms: Float
    weights: FloatArray
    discrepancies: FloatArray
    errors: dict[int, ProblemError] = field(default_factory=dict)

    @classmethod
    def from_answer(cls, answer: Answer, batched: bool) -> CovarianceResult:
        r = _Reader(answer, batched)
        return cls(
            rotation=r.array("rotation.matrix", (3, 3)),
            quaternion=r.array("rotation.quaternion", (4,)),
            covariance=r.array("covariance", (3, 3)),
            rms_angle=r.number("rms_angle"),
            principal_axis=r.array("principal_axis", (3,)),
            principal_rms=r.number("principal_rms"),
            weights=r.array("weights", (3,)),
            discrepancies=r.array("discrepancies", (3,)),
            errors=r.errors(),
        )


@dataclass(frozen=True)
class Contour:
    """One iso-error line: ``points`` (K, 2) of (deviation, difference)."""

    level: float
    points: FloatArray
    closed: bool


@dataclass(frozen=True)
class IsoErrorResult:
    """Huynh §5.1: Φ6 over ``difference`` (rows) × ``deviation`` (columns)."""

    deviation: FloatArray
    difference: FloatArray
    values: FloatArray
    levels: FloatArray
    contours: list[Contour]

    @classmethod
    def from_answer(cls, answer: Answer) -> IsoErrorResult:
        lines = answer.tree("contours") or []
        return cls(
            deviation=answer.array("deviation"),
            difference=answer.array("difference"),
            values=answer.array("values"),
            levels=answer.array("levels"),
            contours=[
                Contour(float(c["level"]), np.asarray(c["points"], dtype=np.float64).reshape(-1, 2),
                        bool(c["closed"]))
                for c in lines
            ],
        )


@dataclass(frozen=True)
class Alignment:
    """The estimate's alignment: reference ≈ scale · rotation · estimate + translation."""

    rotation: FloatArray
    quaternion: FloatArray
    translation: FloatArray
    scale: float


@dataclass(frozen=True)
class TrajectoryResult:
    """evo's APE or RPE: ``errors[name]`` per pose (or pair), ``statistics[name][stat]``
    (rmse, mean, median, std, min, max, sse); ``pairs`` (M, 2) for RPE, else None."""

    count: int
    timestamps: FloatArray | None
    errors: dict[str, FloatArray]
    statistics: dict[str, dict[str, float]]
    alignment: Alignment | None
    association: dict[str, Any]
    pairs: NDArray[np.int64] | None

    @classmethod
    def from_answer(cls, answer: Answer) -> TrajectoryResult:
        alignment = None
        if answer.has("alignment.rotation.matrix"):
            alignment = Alignment(
                rotation=answer.array("alignment.rotation.matrix"),
                quaternion=answer.array("alignment.rotation.quaternion"),
                translation=answer.array("alignment.translation"),
                scale=answer.scalar("alignment.scale"),
            )
        stats = answer.value("statistics") or {}
        return cls(
            count=int(answer.value("count", 0)),
            timestamps=answer.array("timestamps") if answer.has("timestamps") else None,
            errors={name: answer.array(f"errors.{name}") for name in answer.children("errors")},
            statistics={k: dict(v) for k, v in stats.items()},
            alignment=alignment,
            association=dict(answer.tree("association") or {}),
            pairs=answer.array("pairs", np.int64).reshape(-1, 2) if answer.has("pairs") else None,
        )
