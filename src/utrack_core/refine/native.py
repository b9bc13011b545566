"""Track results with box covariances: a ``utrack-detections`` v1 file with an id column.

The native results format is the ``utrack-detections`` v1 format (``docs/formats.md``)
with three extra columns: ``extra:id`` (the track id), ``extra:score`` (the score as the
tracker reported it, -1 included) and ``extra:filled`` (1 for a row that refinement added,
0 for a tracker row). Its covariance columns keep each box's uncertainty,
which a MOTChallenge result file cannot hold.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator

import numpy as np

from ..detections import Detections
from ..errors import FormatError
from ..io.native import FORMAT_NAME, read_detections, write_detections
from ._results import ORIGIN_FILLED, ORIGIN_TRACKER, TrackResults

__all__ = ["FILLED_EXTRA", "ID_EXTRA", "SCORE_EXTRA", "read_track_results", "write_track_results"]

#: Extra column holding the track id.
ID_EXTRA = "id"
#: Extra column holding the score as the tracker reported it (-1 where it has none; the
#: score column, which must lie in [0, 1], holds it clipped).
SCORE_EXTRA = "score"
#: Extra column: 1 where refinement added the row (interpolation, smoother gap filling).
FILLED_EXTRA = "filled"
_EXTRAS = (ID_EXTRA, SCORE_EXTRA, FILLED_EXTRA)


def write_track_results(path: str | os.PathLike[str], results: TrackResults) -> None:
    """Write one sequence's tracks, with covariances, in the native results format (atomic).

    Parameters
    ----------
    path : str or PathLike
        Target file.
    results : TrackResults
        Rows to write; without covariances the file has no covariance columns.

    Examples
    --------
    >>> import tempfile
    >>> r = TrackResults.from_arrays([1, 2], [3, 3], [[0, 0, 2, 4], [1, 0, 3, 4]],
    ...                              covariances=np.eye(4)[None].repeat(2, 0))
    >>> path = os.path.join(tempfile.mkdtemp(), "MOT17-09.utrack.txt")
    >>> write_track_results(path, r)
    >>> back = read_track_results(path)
    >>> back.ids.tolist(), bool(np.array_equal(back.covariances, r.covariances))
    ([3, 3], True)
    """
    order = np.argsort(results.frames, kind="stable")
    frames = results.frames[order]
    bounds = [*np.flatnonzero(np.diff(frames, prepend=-1)).tolist(), len(frames)]
    covs = results.covariances

    def pairs() -> Iterator[tuple[int, Detections]]:
        for a, b in itertools.pairwise(bounds):
            i = order[a:b]
            score = results.scores[i]
            yield int(frames[a]), Detections.trusted(
                results.boxes[i], np.clip(score, 0.0, 1.0), results.labels[i],
                None if covs is None else covs[i],
                {ID_EXTRA: results.ids[i].astype(np.float64), SCORE_EXTRA: score,
                 FILLED_EXTRA: (results.origin[i] == ORIGIN_FILLED).astype(np.float64)},
            )  # fmt: skip

    write_detections(path, pairs(), covariances=covs is not None, extras=_EXTRAS)


def read_track_results(path: str | os.PathLike[str]) -> TrackResults:
    """Read one sequence's tracks: the native results format or a MOTChallenge result file.

    Parameters
    ----------
    path : str or PathLike
        A native results file (line 1 ``# utrack-detections v1``, columns ``extra:id``
        and ``extra:filled``) or a MOTChallenge result file ``frame,id,x,y,w,h,score,...``
        (no covariances then).

    Returns
    -------
    TrackResults

    Raises
    ------
    FormatError
        On a malformed file, or a native file without an ``extra:id`` column.
    """
    name = os.fspath(path)
    with open(name, "rb") as handle:
        native = handle.readline().startswith(FORMAT_NAME.encode())
    if not native:
        from ..io import read_mot_results

        return TrackResults.from_frames(read_mot_results(name))
    parts = list(read_detections(name))
    if not parts:
        return TrackResults.from_arrays([], [], np.zeros((0, 4)))
    if ID_EXTRA not in parts[0][1].extras:
        raise FormatError(name, 2, f"a native results file needs the column 'extra:{ID_EXTRA}' "
                          "(a detections file has none: track it with utrack track)")
    cat = np.concatenate
    covs = [d.covariances for _, d in parts]
    known = [c for c in covs if c is not None]
    filled = [d.extras.get(FILLED_EXTRA, np.zeros(len(d))) for _, d in parts]
    return TrackResults.from_arrays(
        cat([np.full(len(d), f) for f, d in parts]),
        cat([d.extras[ID_EXTRA] for _, d in parts]).astype(np.int64),
        cat([d.boxes for _, d in parts]),
        scores=cat([d.extras.get(SCORE_EXTRA, d.scores) for _, d in parts]),
        labels=cat([d.labels for _, d in parts]),
        covariances=None if len(known) < len(covs) else cat(known),
        origin=np.where(cat(filled) > 0, ORIGIN_FILLED, ORIGIN_TRACKER),
    )  # fmt: skip
