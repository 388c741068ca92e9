"""Trajectories: a TUM, KITTI or EuRoC file by its path, or a dict of arrays."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, Union

from ._npy import wire_array
from ._rotations import rotation_batch

Trajectory = Union[str, "os.PathLike[str]", Mapping[str, Any]]
"""A path to a trajectory file, or ``{"timestamps", "positions", "orientations"}`` arrays."""

FORMATS = ("tum", "kitti", "euroc")


def trajectory_input(value: Trajectory, format: str | None = None,
                     degrees: bool = False) -> dict[str, Any]:
    """The ``TrajectoryInput`` object of the contract, its arrays left as ndarrays.

    A file is sent as its text with its file name, so that the service applies the contract's
    rules when ``format`` is not given (``.csv`` → EuRoC, else 8 columns → TUM, 12 → KITTI).
    A dict needs ``positions`` (N, 3) and ``orientations`` (any rotations the client reads:
    (N, 4) quaternions [w, x, y, z], (N, 3, 3) matrices, a scipy Rotation, a wrapper);
    ``timestamps`` (N,) in seconds are optional.
    """
    if isinstance(value, (str, os.PathLike)):
        path = os.fspath(value)
        with open(path, encoding="utf-8") as f:
            text = f.read()
        out: dict[str, Any] = {"text": text, "filename": os.path.basename(path)}
        if format is not None:
            out["format"] = _format(format)
        return out
    if isinstance(value, Mapping):
        unknown = set(value) - {"timestamps", "positions", "orientations"}
        if unknown:
            raise ValueError(f"trajectory: unknown keys {sorted(unknown)}; expected timestamps, "
                             "positions, orientations")
        if "positions" not in value or "orientations" not in value:
            raise ValueError("trajectory: a dict needs positions and orientations")
        out = {
            "positions": wire_array(value["positions"]),
            "orientations": rotation_batch(value["orientations"], degrees=degrees),
        }
        if value.get("timestamps") is not None:
            out["timestamps"] = wire_array(value["timestamps"])
        return out
    raise TypeError(f"a trajectory is a path or a dict of arrays, not {type(value).__name__}")


def _format(name: str) -> str:
    low = name.lower()
    if low not in FORMATS:
        raise ValueError(f"trajectory format {name!r}: expected one of {', '.join(FORMATS)}")
    return low
