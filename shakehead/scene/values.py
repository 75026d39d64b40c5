"""Frozen values that hold numpy arrays: read-only, checked arrays, and equality and hashing by content."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np


def frozen_array(a: Any, shape: tuple[int, ...], what: str = "array") -> np.ndarray:
    """A read-only float64 copy of ``a`` with ``shape`` (-1 allowed), every value finite.

    Raises
    ------
    ValueError
        On another shape or a NaN or infinite value, naming ``what``.
    """
    arr = np.array(a, dtype=np.float64)
    try:
        arr = arr.reshape(shape)
    except ValueError as err:
        raise ValueError(f"{what}: need shape {shape}, got {arr.shape}") from err
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what}: values must be finite")
    arr.setflags(write=False)
    return arr


def _key(v: Any) -> Any:
    """A hashable, comparable stand-in for a field value (arrays by shape and bytes)."""
    if isinstance(v, np.ndarray):
        return ("ndarray", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, tuple):
        return tuple(_key(x) for x in v)
    return v


class _ByValue:
    """Equality and hashing by field content, for frozen dataclasses that hold arrays."""

    def _fields_key(self) -> tuple:
        return tuple(_key(getattr(self, f.name)) for f in fields(self))

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._fields_key() == other._fields_key()

    def __hash__(self) -> int:
        return hash((self.__class__.__name__, self._fields_key()))
