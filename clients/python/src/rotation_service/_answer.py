"""One view of an answer, whichever transport carried it.

A JSON answer is held as decoded; an NPZ answer as its members (named by their JSON place with
dots) and ``response.json`` (the rest of the answer at its JSON place). :meth:`Answer.array`
reads a numeric field by its dotted place from either: the NPZ member when there is one, else
the JSON values stacked as the service stacks them into members (api.md "Binary arrays": every
array level on the path adds an axis; an item that failed or lacks the field is NaN, 0 or
false). So result classes read every field the same way and get the same arrays either way.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

from ._errors import ProblemError


class _Missing:
    """A slot of a stacked field that an item does not have."""


_MISSING = _Missing()


def _collect(node: Any, keys: list[str]) -> Any:
    """The values at ``keys`` under ``node``, one nesting level per array on the way."""
    if not keys:
        return _MISSING if node is None else node
    if isinstance(node, list):
        return [_collect(item, keys) for item in node]
    if isinstance(node, dict) and "error" not in node and keys[0] in node:
        return _collect(node[keys[0]], keys[1:])
    return _MISSING


def _levels(path: str, meta: Any) -> int:
    """How many arrays of objects lie on ``path`` in ``meta`` (the stacking axes)."""
    node, depth = meta, 0
    for key in path.split("."):
        while isinstance(node, list):
            depth += 1
            node = next((x for x in node if isinstance(x, dict) and key in x), None)
        if not isinstance(node, dict) or key not in node:
            break
        node = node[key]
    return depth


def _fill(dtype: np.dtype[Any]) -> Any:
    if dtype.kind == "f":
        return np.nan
    return False if dtype.kind == "b" else 0


class Answer:
    """An answer's numeric arrays (``members``) and the rest of it (``meta``)."""

    def __init__(self, meta: Any, members: dict[str, NDArray[Any]] | None = None) -> None:
        self.meta: Any = meta
        self.members: dict[str, NDArray[Any]] = members or {}

    def value(self, path: str, default: Any = None) -> Any:
        """The JSON value at a dotted place of ``meta`` (no arrays on the way), or ``default``."""
        node = self.meta
        for key in path.split("."):
            if not isinstance(node, dict) or key not in node:
                return default
            node = node[key]
        return node

    def children(self, path: str) -> list[str]:
        """The keys of the object(s) at dotted ``path`` (through lists), members included."""
        names: list[str] = []
        for node in _nodes(self.meta, path.split(".") if path else []):
            if isinstance(node, dict):
                names.extend(k for k in node if k not in names)
        prefix = f"{path}." if path else ""
        for name in self.members:
            if name.startswith(prefix):
                head = name[len(prefix):].split(".", 1)[0]
                if head not in names:
                    names.append(head)
        return names

    def tree(self, path: str) -> Any:
        """The JSON value at ``path`` (digits index lists: ``results.2.non_unique``) with the
        members under it put back as lists, as the JSON answer has it (None when absent)."""
        keys = path.split(".")
        indices = tuple(int(k) for k in keys if k.isdigit())
        node: Any = self.meta
        for key in keys:
            if isinstance(node, list) and key.isdigit() and int(key) < len(node):
                node = node[int(key)]
            elif isinstance(node, dict) and "error" not in node and key in node:
                node = node[key]
            else:
                node = None
                break
        prefix = ".".join(k for k in keys if not k.isdigit()) + "."
        mine = {n[len(prefix):]: m for n, m in self.members.items() if n.startswith(prefix)}
        if node is None and not mine:
            return None
        out = copy.deepcopy(node) if node is not None else {}
        for rest, member in mine.items():
            _insert(out, rest.split("."), member[indices] if indices else member,
                    under_list=bool(indices))
        return None if node is None and out == {} else out

    def has(self, path: str) -> bool:
        """Whether the answer has a field at ``path`` (as a member or in ``meta``)."""
        if path in self.members:
            return True
        return _has_leaf(_collect(self.meta, path.split(".")))

    def array(
        self, path: str, dtype: DTypeLike = np.float64, shape: tuple[int, ...] = ()
    ) -> NDArray[Any]:
        """The field at dotted ``path`` as an array, stacked over the lists on the way.

        ``shape`` is one item's shape, used when no item has the field (all failed).
        """
        want = np.dtype(dtype)
        member = self.members.get(path)
        if member is not None:
            return member if member.dtype == want else member.astype(want)
        values = _collect(self.meta, path.split("."))
        depth = _levels(path, self.meta)
        return _stack(values, depth, want, shape)

    def scalar(self, path: str, dtype: DTypeLike = np.float64) -> Any:
        """A top-level number or boolean as a Python scalar (NaN/0/false when absent)."""
        return self.array(path, dtype).item()

    def item_errors(self, list_key: str) -> dict[int, ProblemError]:
        """The ``{"error": problem}`` entries of the list at ``list_key``, by index."""
        items = self.value(list_key)
        if not isinstance(items, list):
            return {}
        return {
            i: ProblemError.from_json(item["error"])
            for i, item in enumerate(items)
            if isinstance(item, dict) and "error" in item
        }

    def count(self, list_key: str) -> int:
        """The length of the list at ``list_key`` (0 when there is none)."""
        items = self.value(list_key)
        return len(items) if isinstance(items, list) else 0


def _has_leaf(values: Any) -> bool:
    if isinstance(values, _Missing):
        return False
    if isinstance(values, list):
        return len(values) == 0 or any(_has_leaf(v) for v in values)
    return True


def _stack(values: Any, depth: int, dtype: np.dtype[Any], shape: tuple[int, ...]) -> NDArray[Any]:
    """Nested lists ``depth`` levels deep of leaves (or missing slots) as one array."""
    outer: list[int] = []

    def measure(node: Any, level: int) -> None:
        if level == depth or not isinstance(node, list):
            return
        if len(outer) == level:
            outer.append(len(node))
        elif outer[level] != len(node):
            raise ValueError("ragged field: items have arrays of different lengths")
        for item in node:
            measure(item, level + 1)

    measure(values, 0)
    outer.extend([0] * (depth - len(outer)))
    leaves: list[tuple[tuple[int, ...], Any]] = []

    def gather(node: Any, index: tuple[int, ...]) -> None:
        if len(index) == depth:
            if not isinstance(node, _Missing):
                leaves.append((index, node))
        elif isinstance(node, list):
            for i, item in enumerate(node):
                gather(item, (*index, i))

    gather(values, ())
    present = [(i, np.asarray(v, dtype=dtype)) for i, v in leaves]
    item_shape = present[0][1].shape if present else shape
    out = np.full((*outer, *item_shape), _fill(dtype), dtype=dtype)
    for index, v in present:
        out[index] = v
    return out


def _nodes(node: Any, keys: list[str]) -> list[Any]:
    """Every value at ``keys`` under ``node``, through lists."""
    if isinstance(node, list):
        return [n for item in node for n in _nodes(item, keys)]
    if not keys:
        return [node]
    if isinstance(node, dict) and keys[0] in node:
        return _nodes(node[keys[0]], keys[1:])
    return []


def _insert(node: Any, keys: list[str], value: NDArray[Any], under_list: bool) -> None:
    """Put a member (or its slice) back at ``keys`` in a JSON tree, through its lists."""
    if isinstance(node, list):
        for i, item in enumerate(node):
            _insert(item, keys, value[i], True)
        return
    if not isinstance(node, dict) or "error" in node:
        return
    if len(keys) == 1:
        arr = np.asarray(value)
        if under_list and arr.dtype.kind == "f" and bool(np.isnan(arr).all()):
            return
        node[keys[0]] = arr.tolist()
        return
    child = node.get(keys[0])
    if child is None:
        child = node[keys[0]] = {}
    _insert(child, keys[1:], value, under_list)
