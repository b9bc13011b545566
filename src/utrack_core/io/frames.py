"""Turn the sparse ``(frame, Detections)`` pairs of a file into one entry per frame."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from ..detections import Detections
from ..errors import UtrackError

__all__ = ["iter_frames"]


def iter_frames(
    pairs: Iterable[tuple[int, Detections]],
    first: int = 1,
    last: int | None = None,
    *,
    with_covariances: bool = False,
) -> Iterator[tuple[int, Detections]]:
    """Yield every frame from `first` to `last`, with empty detections where `pairs` has none.

    Trackers must see every frame, empty ones included (their ``update`` is called once
    per frame), while the readers skip frames without rows. This fills the gaps.

    Parameters
    ----------
    pairs : iterable of (int, Detections)
        Frames in strictly increasing order, e.g. from
        :func:`~utrack_core.io.read_detections`. Consumed lazily.
    first : int
        First frame to yield (frames of `pairs` before it are skipped).
    last : int, optional
        Last frame to yield (e.g. ``seqLength`` from ``seqinfo.ini``); `pairs` is not
        read beyond it. ``None``: up to the last frame of `pairs`.
    with_covariances : bool
        Whether the filled-in empty frames carry a (0, 4, 4) covariance array.

    Yields
    ------
    (int, Detections)
        ``(frame, detections)`` for ``frame = first, first + 1, ..., last``.

    Raises
    ------
    UtrackError
        If the frames of `pairs` are not strictly increasing, or ``last < first - 1``.

    Examples
    --------
    >>> one = Detections(boxes=[[0, 0, 1, 1]], scores=[0.5])
    >>> [(f, len(d)) for f, d in iter_frames([(2, one), (4, one)], 1, 5)]
    [(1, 0), (2, 1), (3, 0), (4, 1), (5, 0)]
    """
    if last is not None and last < first - 1:
        raise UtrackError(f"last must be >= first - 1, got first={first}, last={last}")
    empty = Detections.empty(with_covariances=with_covariances)
    expected = first
    previous: int | None = None
    for frame, dets in pairs:
        if previous is not None and frame <= previous:
            raise UtrackError(
                f"frames must be strictly increasing: frame {frame} after frame {previous}"
            )
        previous = frame
        if frame < first:
            continue
        if last is not None and frame > last:
            break
        while expected < frame:
            yield expected, empty
            expected += 1
        yield frame, dets
        expected = frame + 1
    if last is not None:
        while expected <= last:
            yield expected, empty
            expected += 1
