"""A struct of arrays holding every live track of a tracker (no per-track objects)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt


class TrackStore:
    """Named arrays sharing a leading dimension T (one row per track).

    Rows are reordered and compacted with :meth:`take`; new rows are added with
    :meth:`concat`. All operations are vectorised over rows.
    """

    __slots__ = ("_arrays",)

    def __init__(self, arrays: Mapping[str, npt.NDArray[Any]]) -> None:
        self._arrays = dict(arrays)

    @classmethod
    def empty_like(cls, spec: Mapping[str, tuple[tuple[int, ...], Any]]) -> TrackStore:
        """Empty store from ``{name: (trailing_shape, dtype)}``."""
        return cls({k: np.zeros((0, *shape), dtype=dt) for k, (shape, dt) in spec.items()})

    def __len__(self) -> int:
        return int(next(iter(self._arrays.values())).shape[0])

    def __getattr__(self, name: str) -> npt.NDArray[Any]:
        try:
            return self._arrays[name]
        except KeyError:
            raise AttributeError(name) from None

    def __getitem__(self, name: str) -> npt.NDArray[Any]:
        return self._arrays[name]

    def __setitem__(self, name: str, value: npt.NDArray[Any]) -> None:
        self._arrays[name] = value

    def take(self, index: Any) -> TrackStore:
        """Rows `index` (int array or boolean mask), in that order."""
        return TrackStore({k: v[index] for k, v in self._arrays.items()})

    def concat(self, other: TrackStore) -> TrackStore:
        """Rows of self followed by rows of `other`."""
        return TrackStore({k: np.concatenate([v, other[k]]) for k, v in self._arrays.items()})

    def names(self) -> list[str]:
        """Names of the arrays."""
        return list(self._arrays)
