"""The offline refinement pipeline: the chosen steps, in order, over finished tracks."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy.typing as npt

from ..errors import UtrackError
from ..tracks import Tracks
from ._results import TrackResults
from ._warps import as_frame_warps
from .config import RECOMMENDED_STEPS, STEPS, RefineConfig, Step
from .interpolate import interpolate_tracks
from .smooth import smooth_tracks
from .stitch import stitch_tracks

__all__ = ["parse_steps", "refine_frames", "refine_tracks"]

_STEP_FUNCTIONS: dict[str, Callable[..., TrackResults]] = {
    "stitch": stitch_tracks,
    "interpolate": interpolate_tracks,
    "smooth": smooth_tracks,
}


def parse_steps(steps: str | Sequence[str]) -> tuple[Step, ...]:
    """Check a list of steps (or ``"a,b"``): known names, each once, in pipeline order.

    Parameters
    ----------
    steps : str or sequence of str
        Names from :data:`~utrack_core.refine.STEPS`; ``"recommended"`` stands for
        :data:`~utrack_core.refine.RECOMMENDED_STEPS`.

    Returns
    -------
    tuple of str

    Raises
    ------
    UtrackError
        For an unknown or repeated step, an empty list, or steps out of order.

    Examples
    --------
    >>> parse_steps("stitch,smooth")
    ('stitch', 'smooth')
    """
    names = [s.strip() for s in steps.split(",")] if isinstance(steps, str) else list(steps)
    if names == ["recommended"]:
        return RECOMMENDED_STEPS
    unknown = [n for n in names if n not in STEPS]
    if unknown or not names:
        import difflib

        close = difflib.get_close_matches(unknown[0], STEPS, n=1) if unknown else []
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise UtrackError(
            f"unknown offline step {unknown[0]!r}{hint} (steps: {', '.join(STEPS)}, "
            "comma-separated, or 'recommended')"
            if unknown
            else "no offline step given (steps: " + ", ".join(STEPS) + ")"
        )
    if len(set(names)) != len(names):
        raise UtrackError(f"offline step listed twice in {','.join(names)!r}")
    order = [STEPS.index(n) for n in names]
    if order != sorted(order):
        raise UtrackError(
            f"offline steps {','.join(names)!r} out of order: they run as "
            f"{','.join(STEPS)} (stitch before filling gaps; smoothing last)"
        )
    return tuple(names)  # type: ignore[arg-type]


def refine_tracks(
    results: TrackResults,
    *,
    steps: str | Sequence[str] = RECOMMENDED_STEPS,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | None = None,
) -> TrackResults:
    """Refine one sequence's finished tracks.

    Parameters
    ----------
    results : TrackResults
        All rows of one sequence (e.g. ``TrackResults.from_frames(track_frames(...))``).
    steps : str or sequence of {"stitch", "interpolate", "smooth"}, keyword-only
        Steps to apply, in this order (default :data:`RECOMMENDED_STEPS`).
    config : RefineConfig, optional, keyword-only
        Settings; defaults name their source.
    camera_motion : array_like, shape (N, 2, 3), optional, keyword-only
        Per-frame camera warps, ``camera_motion[f - 1]`` from MOT frame ``f - 1`` into
        ``f`` (a GMC file's lines, :func:`utrack_core.io.gmc.read_gmc`): every step then
        moves with the camera (docs/offline.md). None, or identities only: the output
        without camera motion, bit for bit.

    Returns
    -------
    TrackResults

    Raises
    ------
    UtrackError
        For unknown, repeated or out-of-order steps, or camera warps of the wrong shape,
        too few for the tracks' frames, or not invertible.

    Examples
    --------
    >>> frames = [1, 2, 3, 4, 5, 6, 10, 11, 12, 13, 14, 15]
    >>> boxes = [[2.0 * f, 0, 2.0 * f + 20, 50] for f in frames]
    >>> r = TrackResults.from_arrays(frames, [1] * 6 + [2] * 6, boxes)
    >>> out = refine_tracks(r, steps=("stitch", "interpolate"))
    >>> out.ids.tolist() == [1] * 15, out.boxes[out.frames == 8, 0].tolist()
    (True, [16.0])
    """
    cfg = RefineConfig() if config is None else config
    names = parse_steps(steps)
    last = int(results.frames.max()) if len(results) else 0
    warps = as_frame_warps(camera_motion, last)  # checked once, before any step
    for step in names:
        results = _STEP_FUNCTIONS[step](results, config=cfg, camera_motion=warps)
    return results


def refine_frames(
    pairs: Iterable[tuple[int, Tracks]],
    *,
    steps: str | Sequence[str] = RECOMMENDED_STEPS,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | None = None,
) -> list[tuple[int, Tracks]]:
    """:func:`refine_tracks` on ``(frame, Tracks)`` pairs, e.g. a tracker's whole output.

    Parameters
    ----------
    pairs : iterable of (int, Tracks)
        Frames of one sequence.
    steps, config, camera_motion
        As for :func:`refine_tracks`.

    Returns
    -------
    list of (int, Tracks)
        Non-empty frames in increasing order (a filled row has ``detection_index`` -1).
    """
    refined = refine_tracks(TrackResults.from_frames(pairs), steps=steps, config=config,
                            camera_motion=camera_motion)
    return list(refined.to_frames())
