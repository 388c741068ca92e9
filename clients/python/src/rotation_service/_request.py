"""A request as a JSON-like tree whose array leaves are ndarrays, in either transport.

The tree is the JSON request of the contract with ndarrays where the arrays go, and
:class:`Stacked` where a list of same-size problems goes (``problems``, ``frames``): its arrays
carry one more leading axis and its other fields apply to every problem. As JSON the arrays
become lists and a ``Stacked`` a list of problem objects; as ``multipart/form-data`` every
array is an NPY part named by its place with dots and the rest is the ``request`` part
(api.md "Binary arrays"), a ``Stacked`` being the object of its shared fields there.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Stacked:
    """``count`` problems of one size: arrays with a leading axis of ``count``, shared fields."""

    fields: dict[str, Any]
    count: int


def arrays_of(tree: Any, prefix: str = "") -> list[tuple[str, NDArray[Any]]]:
    """Every ndarray leaf of ``tree`` with its dotted place."""
    out: list[tuple[str, NDArray[Any]]] = []
    if isinstance(tree, Stacked):
        tree = tree.fields
    if isinstance(tree, np.ndarray):
        out.append((prefix, tree))
    elif isinstance(tree, dict):
        for key, value in tree.items():
            out.extend(arrays_of(value, f"{prefix}.{key}" if prefix else key))
    return out


def without_arrays(tree: Any) -> Any:
    """``tree`` less its ndarray leaves (objects left empty by them dropped): the request part."""
    if isinstance(tree, Stacked):
        tree = tree.fields
    if isinstance(tree, dict):
        out = {}
        for key, value in tree.items():
            if isinstance(value, np.ndarray):
                continue
            kept = without_arrays(value)
            if isinstance(kept, dict) and not kept and isinstance(value, (dict, Stacked)):
                continue
            out[key] = kept
        return out
    return tree


def _problem(tree: Any, i: int) -> Any:
    """Problem ``i`` of a stacked tree: every array sliced at ``i`` on its leading axis."""
    if isinstance(tree, np.ndarray):
        return tree[i]
    if isinstance(tree, dict):
        return {k: _problem(v, i) for k, v in tree.items()}
    return tree


def as_json_tree(tree: Any) -> Any:
    """The JSON form: arrays as nested lists, a :class:`Stacked` as a list of problems."""
    if isinstance(tree, Stacked):
        return [as_json_tree(_problem(tree.fields, i)) for i in range(tree.count)]
    if isinstance(tree, np.ndarray):
        return tree.tolist()
    if isinstance(tree, dict):
        return {k: as_json_tree(v) for k, v in tree.items()}
    if isinstance(tree, (list, tuple)):
        return [as_json_tree(v) for v in tree]
    if isinstance(tree, np.generic):
        return tree.item()
    return tree


def dumps(tree: Any) -> bytes:
    """Compact JSON; NaN or infinity are a ValueError (JSON has no word for them)."""
    return json.dumps(tree, separators=(",", ":"), allow_nan=False).encode("utf-8")


def all_finite(arrays: list[tuple[str, NDArray[Any]]]) -> bool:
    return all(bool(np.isfinite(a).all()) for _, a in arrays)
