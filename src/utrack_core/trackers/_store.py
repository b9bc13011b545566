"""A struct of arrays holding every live track of a tracker (no per-track objects).

Fields are declared as ``{name: (trailing_shape, dtype)}``. Fields with a scalar or 1-D
trailing shape and the same dtype are packed side by side into one 2-D block, and each
matrix-valued field (covariances) is a block of its own, so reordering the store
(:meth:`TrackStore.take`) or appending rows (:meth:`TrackStore.concat`) costs one array
operation per block rather than per field. A field is read as a view into its block:
``store.age[rows] += 1`` writes through.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

Spec = Mapping[str, tuple[tuple[int, ...], Any]]


class _Layout:
    """Where each field lives: ``name -> (block, column slice or None, scalar?)``."""

    __slots__ = ("blocks", "fields", "views")

    def __init__(self, spec: Spec) -> None:
        widths: dict[str, int] = {}
        self.fields: dict[str, tuple[str, slice | None, bool]] = {}
        self.blocks: dict[str, tuple[tuple[int, ...], Any]] = {}
        for name, (shape, dtype) in spec.items():
            dt = np.dtype(dtype)
            if len(shape) <= 1:
                key = f"packed_{dt.name}"
                start = widths.get(key, 0)
                width = shape[0] if shape else 1
                widths[key] = start + width
                self.fields[name] = (key, slice(start, start + width), not shape)
            else:
                self.fields[name] = (name, None, False)
                self.blocks[name] = (shape, dt)
        for key, width in widths.items():
            self.blocks[key] = ((width,), np.dtype(key.removeprefix("packed_")))
        self.views = _views_of(self.fields)

    def __setstate__(self, state: tuple[Any, dict[str, Any]]) -> None:
        # Layouts pickled before `views` existed rebuild it from their fields.
        for name, value in state[1].items():
            object.__setattr__(self, name, value)
        if "views" not in state[1]:
            self.views = _views_of(self.fields)


def _views_of(
    fields: dict[str, tuple[str, slice | None, bool]],
) -> list[tuple[str, str, int | slice | None]]:
    """(name, block, index into the block's columns or None) of each field's view."""
    return [
        (name, block, None if cols is None else (cols.start if scalar else cols))
        for name, (block, cols, scalar) in fields.items()
    ]


class TrackStore:
    """Named arrays sharing a leading dimension T (one row per track).

    Rows are reordered and compacted with :meth:`take`; new rows are added with
    :meth:`concat`. All operations are vectorised over rows.
    """

    def __init__(self, layout: _Layout, blocks: dict[str, npt.NDArray[Any]]) -> None:
        self._layout = layout
        self._blocks = blocks
        self._len = int(next(iter(blocks.values())).shape[0])  # blocks never change length

    @classmethod
    def empty_like(cls, spec: Spec | _Layout) -> TrackStore:
        """Empty store from ``{name: (trailing_shape, dtype)}`` (or a layout)."""
        return cls.zeros(spec, 0)

    @classmethod
    def zeros(cls, spec: Spec | _Layout, n: int) -> TrackStore:
        """Store of `n` all-zero rows."""
        layout = spec if isinstance(spec, _Layout) else _Layout(spec)
        blocks = {k: np.zeros((n, *shape), dtype=dt) for k, (shape, dt) in layout.blocks.items()}
        return cls._with_views(layout, blocks)

    @classmethod
    def from_fields(cls, like: TrackStore, fields: Mapping[str, npt.ArrayLike]) -> TrackStore:
        """Store with the layout of `like` whose rows are given field by field (all fields)."""
        first = next(iter(fields.values()))
        out = cls.zeros(like._layout, len(np.asarray(first)))
        for name, value in fields.items():
            out[name] = value
        return out

    def __len__(self) -> int:
        return self._len

    def __reduce__(self) -> tuple[Any, ...]:
        # Copies and pickles carry the layout and the blocks only: the cached field views
        # would otherwise become arrays of their own, and writes through them would no
        # longer reach the blocks.
        return (TrackStore, (self._layout, self._blocks))

    def __getattr__(self, name: str) -> npt.NDArray[Any]:
        # Only called for names not yet in the instance dict: build the field's view once
        # (a store's blocks never change; take/concat make new stores). Private and dunder
        # names are never fields (and are looked up before _layout exists while unpickling).
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            block, cols, scalar = self._layout.fields[name]
        except KeyError:
            raise AttributeError(name) from None
        arr = self._blocks[block]
        view = arr if cols is None else (arr[:, cols.start] if scalar else arr[:, cols])
        self.__dict__[name] = view
        return view

    def __getitem__(self, name: str) -> npt.NDArray[Any]:
        # the field's view, built with the store or on first access (never a private name)
        view = None if name[:1] == "_" else self.__dict__.get(name)
        return self.__getattr__(name) if view is None else view

    def __setitem__(self, name: str, value: npt.ArrayLike) -> None:
        """Overwrite every row of field `name`."""
        self[name][...] = value

    def take(self, index: Any) -> TrackStore:
        """Rows `index` (int array or boolean mask), in that order."""
        blocks = self._blocks
        # ndarray.take / compress gather rows of a 2-D or 3-D block in a third of the time
        # of fancy indexing (same rows, same errors for out-of-range indices); anything else
        # (lists, a mask of the wrong length, which fancy indexing rejects) goes the long way.
        if isinstance(index, np.ndarray):
            if index.dtype.kind in "iu":
                return TrackStore._with_views(
                    self._layout, {k: v.take(index, 0) for k, v in blocks.items()}
                )
            if index.dtype == np.bool_ and index.shape == (self._len,):
                return TrackStore._with_views(
                    self._layout, {k: v.compress(index, 0) for k, v in blocks.items()}
                )
        return TrackStore._with_views(self._layout, {k: v[index] for k, v in blocks.items()})

    def concat(self, other: TrackStore) -> TrackStore:
        """Rows of self followed by rows of `other` (same layout)."""
        return TrackStore._with_views(
            self._layout,
            {k: np.concatenate([v, other._blocks[k]]) for k, v in self._blocks.items()},
        )

    @classmethod
    def _with_views(cls, layout: _Layout, blocks: dict[str, npt.NDArray[Any]]) -> TrackStore:
        # A tracker reads nearly every field of the store it keeps for the next frame:
        # building the views in one loop costs a third of reaching __getattr__ per field.
        out = cls(layout, blocks)
        d = out.__dict__
        for name, block, index in layout.views:
            arr = blocks[block]
            d[name] = arr if index is None else arr[:, index]
        return out

    def names(self) -> list[str]:
        """Names of the fields."""
        return list(self._layout.fields)
