"""Rotations as numpy users hold them, turned into the service's rotation batches.

A plain array is read by its shape: ``(N, 4)`` (or ``(4,)``) quaternions ``[w, x, y, z]``,
``(N, 3, 3)`` (or ``(3, 3)``) rotation matrices. A scipy ``Rotation`` is taken as it is (its
``as_quat()``, scalar last), recognised by its methods so that scipy is never imported here.
Every other kind is said with a wrapper: :class:`Quaternions` (``scalar_last``),
:class:`Matrices` (``orthonormalize``, ``tolerance``), :class:`Euler`, :class:`RotationVectors`,
:class:`AxisAngles` (``degrees`` on the three angle kinds). Arrays with one more leading axis
are sets of rotations (the problems of ``Client.mean``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, Union, cast, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._npy import wire_array


@dataclass(frozen=True)
class Quaternions:
    """Quaternions ``[w, x, y, z]``, or ``[x, y, z, w]`` with ``scalar_last=True`` (scipy's)."""

    array: ArrayLike
    scalar_last: bool = False


@dataclass(frozen=True)
class Matrices:
    """Rotation matrices (row-major 3 × 3); ``orthonormalize`` projects each onto SO(3)."""

    array: ArrayLike
    orthonormalize: bool = False
    tolerance: float | None = None


@dataclass(frozen=True)
class Euler:
    """Euler angles of ``sequence`` (scipy's: ``"ZYX"`` intrinsic, ``"xyz"`` extrinsic)."""

    angles: ArrayLike
    sequence: str
    degrees: bool = False


@dataclass(frozen=True)
class RotationVectors:
    """Rotation vectors: angle × unit axis (radians, or ``degrees=True``)."""

    array: ArrayLike
    degrees: bool = False


@dataclass(frozen=True)
class AxisAngles:
    """``[ax, ay, az, angle]`` rows, the axis of any non-zero length."""

    array: ArrayLike
    degrees: bool = False


@runtime_checkable
class RotationLike(Protocol):
    """What the client needs of a scipy ``Rotation`` (matched by its methods, not imported)."""

    def as_quat(self) -> Any: ...

    def as_matrix(self) -> Any: ...

    def as_rotvec(self) -> Any: ...


Rotations = Union[Quaternions, Matrices, Euler, RotationVectors, AxisAngles, RotationLike,
                  ArrayLike]
"""Anything the client reads as rotations (see the module documentation)."""

_ELEMENT = {
    "quaternions": (4,),
    "matrices": (3, 3),
    "rotation_vectors": (3,),
    "axis_angles": (4,),
    "euler": (3,),
}


def _is_scipy_rotation(value: Any) -> bool:
    return all(callable(getattr(value, m, None)) for m in ("as_quat", "as_matrix", "as_rotvec"))


def _angles(arr: NDArray[Any], given_degrees: bool, want_degrees: bool) -> NDArray[Any]:
    if given_degrees == want_degrees:
        return arr
    return np.asarray(arr * (180.0 / math.pi) if want_degrees else arr * (math.pi / 180.0))


def rotation_batch(
    value: Rotations, degrees: bool = False, sets: bool | None = False
) -> dict[str, Any]:
    """The rotation batch object of ``value``, its array left as an ndarray.

    ``degrees`` is the request's unit: angles given in the other unit are converted.
    ``sets=True`` expects one more leading axis (a set of rotations per row); ``None`` takes
    it when the array has it.
    """
    batch: dict[str, Any]
    if isinstance(value, Quaternions):
        batch = {"quaternions": value.array}
        if value.scalar_last:
            batch["scalar_last"] = True
    elif isinstance(value, Matrices):
        batch = {"matrices": value.array}
        if value.orthonormalize:
            batch["orthonormalize"] = True
        if value.tolerance is not None:
            batch["tolerance"] = float(value.tolerance)
    elif isinstance(value, Euler):
        batch = {
            "euler": _angles(wire_array(value.angles), value.degrees, degrees),
            "sequence": value.sequence,
        }
    elif isinstance(value, RotationVectors):
        batch = {"rotation_vectors": _angles(wire_array(value.array), value.degrees, degrees)}
    elif isinstance(value, AxisAngles):
        arr = wire_array(value.array)
        if value.degrees != degrees and arr.ndim >= 1 and arr.shape[-1] == 4:
            arr = np.concatenate([arr[..., :3], _angles(arr[..., 3:], value.degrees, degrees)],
                                 axis=-1)
        batch = {"axis_angles": arr}
    elif _is_scipy_rotation(value):
        batch = {"quaternions": cast(RotationLike, value).as_quat(), "scalar_last": True}
    else:
        arr = np.asarray(value)
        if arr.ndim >= 1 and arr.shape[-1] == 4:
            batch = {"quaternions": arr}
        elif arr.ndim >= 2 and arr.shape[-2:] == (3, 3):
            batch = {"matrices": arr}
        else:
            raise ValueError(
                f"rotations of shape {arr.shape}: an (N, 4) array is quaternions [w, x, y, z], "
                "an (N, 3, 3) array matrices; say other kinds with Quaternions, Matrices, Euler, "
                "RotationVectors or AxisAngles"
            )
    key, arr = batch_array(batch)
    element = _ELEMENT[key]
    if sets is None:
        sets = arr.ndim == len(element) + 2
    extra = 1 if sets else 0
    want = len(element) + 1 + extra
    if arr.ndim == want - 1 and not sets:
        arr = arr.reshape((1, *arr.shape))
    if arr.ndim != want or arr.shape[arr.ndim - len(element) :] != element:
        what = "sets of " if sets else ""
        raise ValueError(
            f"{what}{key}: expected shape {('P',) * extra + ('N',) + element}, got {arr.shape}"
        )
    batch[key] = arr
    return batch


def batch_array(batch: dict[str, Any]) -> tuple[str, NDArray[Any]]:
    """The kind and the array of a rotation batch made by :func:`rotation_batch`."""
    key = next(k for k in _ELEMENT if k in batch)
    return key, wire_array(batch[key])
