"""Array types of rpmap's signatures (shapes and units are in each docstring)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

#: float64 arrays: poses, Jacobians, forces, grid values.
FloatArray = npt.NDArray[np.float64]
#: bool arrays: masks (reachable, good, undecided).
BoolArray = npt.NDArray[np.bool_]
#: int64 arrays: indices, labels, counts.
IntArray = npt.NDArray[np.int64]
#: A value JSON can store (provenance, settings, summaries); sequences are written as lists.
JsonValue: TypeAlias = (
    None | bool | int | float | str | Sequence["JsonValue"] | Mapping[str, "JsonValue"]
)

__all__ = ["BoolArray", "FloatArray", "IntArray", "JsonValue"]
