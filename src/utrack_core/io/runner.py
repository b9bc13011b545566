"""Run a tracker over a sequence: detection file in, MOTChallenge result file out.

The command line (``utrack track``) and the benchmarks use these; so can a user's own
scripts. Trackers are named ``bytetrack``, ``ocsort``, ``ut-bytetrack`` and
``ut-ocsort`` (UncertaintyTrack on top of the base tracker, paper settings).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, Protocol

from .._typing import FloatArray
from ..config import ByteTrackConfig, OCSORTConfig, apply_overrides
from ..detections import Detections
from ..errors import UtrackError
from ..presets import baseline, uncertaintytrack
from ..trackers import OCSORT, ByteTrack
from ..tracks import Tracks

if TYPE_CHECKING:
    from ..refine import TrackResults
    from .mot import ScoreMode

__all__ = [
    "TRACKER_NAMES",
    "SequenceResult",
    "Tracker",
    "build_tracker",
    "track_file",
    "track_frames",
    "track_sequence",
    "tracker_config",
]

TrackerName = Literal["bytetrack", "ocsort", "ut-bytetrack", "ut-ocsort"]
#: Names of the trackers: the baselines and their UncertaintyTrack variants (paper settings).
TRACKER_NAMES: tuple[str, ...] = ("bytetrack", "ocsort", "ut-bytetrack", "ut-ocsort")


class Tracker(Protocol):
    """What every tracker offers: one ``update`` per frame and ``reset``."""

    def update(
        self, detections: Detections, *, frame_gap: int = 1, camera_motion: Any = None
    ) -> Tracks:
        """Advance one frame (`camera_motion`: a (2, 3) warp, "innovations" or None)."""
        ...

    def reset(self) -> None:
        """Forget all tracks."""
        ...


def tracker_config(
    name: str,
    *,
    dataset: Literal["mot17", "bdd100k"] = "mot17",
    released: bool = False,
    variant: Literal["paper", "calibrated"] = "paper",
    overrides: Sequence[str] = (),
) -> ByteTrackConfig | OCSORTConfig:
    """Return the configuration of a named tracker with ``key=value`` overrides applied.

    Parameters
    ----------
    name : {"bytetrack", "ocsort", "ut-bytetrack", "ut-ocsort"}
        Base tracker or its UncertaintyTrack variant.
    dataset : {"mot17", "bdd100k"}, keyword-only
        Selects the paper's thresholds for the UncertaintyTrack variants.
    released : bool, keyword-only
        Use the authors' released behaviour where it differs from the paper.
    variant : {"paper", "calibrated"}, keyword-only
        UncertaintyTrack variant of the ``ut-`` trackers
        (:func:`utrack_core.presets.uncertaintytrack`); ignored by the baselines.
    overrides : sequence of str, keyword-only
        ``key=value`` items (dotted keys for the ``uncertainty`` block).

    Returns
    -------
    ByteTrackConfig or OCSORTConfig

    Examples
    --------
    >>> tracker_config("ut-ocsort", overrides=["uncertainty.tau1=0.5"]).uncertainty.tau1
    0.5
    """
    if name not in TRACKER_NAMES:
        raise UtrackError(f"unknown tracker {name!r}; choose one of {list(TRACKER_NAMES)}")
    base = "bytetrack" if name.endswith("bytetrack") else "ocsort"
    if name.startswith("ut-"):
        cfg: ByteTrackConfig | OCSORTConfig = uncertaintytrack(  # type: ignore[call-overload]
            base, dataset, released=released, variant=variant
        )
    else:
        cfg = baseline(base, dataset)  # type: ignore[call-overload]
    return apply_overrides(cfg, overrides)


def build_tracker(config: ByteTrackConfig | OCSORTConfig) -> ByteTrack | OCSORT:
    """Return a new tracker for a configuration."""
    if isinstance(config, ByteTrackConfig):
        return ByteTrack(config)
    if isinstance(config, OCSORTConfig):
        return OCSORT(config)
    raise UtrackError(f"expected a ByteTrackConfig or OCSORTConfig, got {type(config).__name__}")


def track_frames(
    tracker: Tracker, frames: Iterable[tuple[int, Detections]]
) -> Iterator[tuple[int, Tracks]]:
    """Update `tracker` on every frame and yield its output.

    Parameters
    ----------
    tracker : Tracker
        A fresh (or reset) tracker.
    frames : iterable of (int, Detections)
        Strictly increasing frames. A jump from frame ``f`` to ``f + k`` passes
        ``frame_gap=k`` (use :func:`~utrack_core.io.iter_frames` to feed empty frames
        instead, as the reference evaluators do).

    Yields
    ------
    (int, Tracks)
    """
    previous: int | None = None
    for frame, dets in frames:
        gap = 1 if previous is None else frame - previous
        if gap < 1:
            raise UtrackError(f"frames must increase strictly; got {frame} after {previous}")
        previous = frame
        yield frame, tracker.update(dets, frame_gap=gap)


@dataclass(frozen=True)
class SequenceResult:
    """Summary of one tracked sequence.

    Attributes
    ----------
    frames : int
        Frames processed.
    detections : int
        Detections read.
    rows : int
        Result rows written.
    seconds : float
        Wall time of the tracking loop (reading and writing included).
    """

    frames: int
    detections: int
    rows: int
    seconds: float


def track_file(
    tracker: Tracker,
    detections_path: str | os.PathLike[str],
    output_path: str | os.PathLike[str],
    *,
    first_frame: int = 1,
    last_frame: int | None = None,
    renumber: bool = False,
    min_box_area: float = 0.0,
    scores: ScoreMode = "strict",
    decimals: int | None = None,
    score_decimals: int | None = None,
    camera_motion: str | os.PathLike[str] | None = None,
    camera_motion_min_shift: float = 0.0,
    image_size: tuple[float, float] | None = None,
    refine: Callable[[list[tuple[int, Tracks]]], Iterable[tuple[int, Tracks]]] | None = None,
    offline_steps: Sequence[str] | None = None,
    results_format: Literal["mot", "native"] = "mot",
) -> SequenceResult:
    """Track one sequence from a detection file into a MOTChallenge or native result file.

    Parameters
    ----------
    tracker : Tracker
        A fresh tracker.
    detections_path : str or PathLike
        ``utrack-detections`` or MOTChallenge ``det.txt`` file.
    output_path : str or PathLike
        Result file (written atomically): ``frame,id,x,y,w,h,score,-1,-1,-1``, or the
        native results format with each box's covariance (`results_format`).
    first_frame, last_frame : int, keyword-only
        Frames to track (inclusive; ``last_frame=None``: to the last detection). Every
        frame in the range is fed to the tracker, empty ones included.
    renumber : bool, keyword-only
        Write frames renumbered from 1 (``frame - first_frame + 1``), as the MOT17
        half-val ground truth expects.
    min_box_area : float, keyword-only
        Drop output boxes with ``w * h <= min_box_area`` (the reference evaluators use 100;
        0 keeps everything). Reported, explicit output filter.
    scores : {"strict", "clip", "rescale"}, keyword-only
        Scores outside [0, 1] in a MOTChallenge detection file (see
        :func:`~utrack_core.io.read_mot_detections`).
    decimals, score_decimals : int, optional, keyword-only
        Rounding of the written boxes and scores (see
        :func:`~utrack_core.io.write_mot_results`); default: exact.
    camera_motion : str or PathLike, optional, keyword-only
        A GMC file of the full sequence (:mod:`utrack_core.io.gmc`; MOT frame ``f`` is
        entered with its line ``f - 1``), or ``"innovations"`` (estimated from the
        tracker's own matches); default: no camera-motion compensation.
    camera_motion_min_shift : float, keyword-only
        Warps of the file that move no corner of the `image_size` (width, height) image
        by this many pixels are used as the identity
        (:func:`~utrack_core.camera_motion.suppress_small_warps`); 0 or no `image_size`:
        every warp as given.
    image_size : (float, float), optional, keyword-only
        Width and height of the frames in pixels (``seqinfo.ini``).
    refine : callable, optional, keyword-only
        Offline refinement of the whole sequence's output before the output filter, e.g.
        ``functools.partial(utrack_core.refine.refine_frames, steps=...)``: it takes the
        list of ``(frame, Tracks)`` and returns the refined pairs. Default: none (the
        tracker's output is written frame by frame as it comes).
    offline_steps : sequence of str, optional, keyword-only
        Offline refinement by named steps (:func:`utrack_core.refine.refine_tracks`), the
        command line's ``--offline``; unlike `refine` it keeps which rows refinement
        added (the native format's ``extra:filled``). Not together with `refine`. With a
        `camera_motion` file the steps move with the same warps the tracker was given
        (docs/offline.md); ``"innovations"`` leaves them in image pixels (no warps are
        kept).
    results_format : {"mot", "native"}, keyword-only
        ``"native"``: the native track results (:mod:`utrack_core.refine.native`): exact
        boxes, the tracker's (or the smoother's) covariance of every box, ids, raw
        scores and ``extra:filled``; `decimals` do not apply.

    Returns
    -------
    SequenceResult
    """
    from . import iter_frames, read_detections, write_mot_results

    if results_format not in ("mot", "native"):
        raise UtrackError(f"results_format must be 'mot' or 'native', got {results_format!r}")
    if refine is not None and offline_steps is not None:
        raise UtrackError("give refine or offline_steps, not both")
    frames = None if last_frame is None else range(first_frame, last_frame + 1)
    counts = {"frames": 0, "dets": 0, "rows": 0}
    start = time.perf_counter()

    warps = _camera_motion_warps(camera_motion, camera_motion_min_shift, image_size)
    warp_of = _camera_motion_source(camera_motion, warps)

    def tracked() -> Iterator[tuple[int, Tracks]]:
        pairs = read_detections(detections_path, frames=frames, scores=scores)
        for frame, dets in iter_frames(pairs, first_frame, last_frame):
            counts["frames"] += 1
            counts["dets"] += len(dets)
            out = (
                tracker.update(dets) if warp_of is None
                else tracker.update(dets, camera_motion=warp_of(frame))
            )
            yield frame, out

    def rows(output: Iterable[tuple[int, Tracks]]) -> Iterator[tuple[int, Tracks]]:
        for frame, out in output:
            if min_box_area > 0 and len(out):
                wh = out.boxes[:, 2:] - out.boxes[:, :2]
                out = out[wh[:, 0] * wh[:, 1] > min_box_area]
            counts["rows"] += len(out)
            yield (frame - first_frame + 1 if renumber else frame), out

    if results_format == "mot" and offline_steps is None:  # streams, frame by frame
        output = tracked() if refine is None else iter(refine(list(tracked())))
        write_mot_results(output_path, rows(output), decimals=decimals,
                          score_decimals=score_decimals)
    else:
        results = _refined_results(tracked(), refine, offline_steps, warps)
        if results_format == "mot":
            write_mot_results(output_path, rows(results.to_frames()), decimals=decimals,
                              score_decimals=score_decimals)
        else:
            from ..refine.native import write_track_results

            kept = _filtered_results(results, min_box_area, first_frame - 1 if renumber else 0)
            counts["rows"] = len(kept)
            write_track_results(output_path, kept)
    return SequenceResult(
        counts["frames"], counts["dets"], counts["rows"], time.perf_counter() - start
    )


def _refined_results(
    pairs: Iterable[tuple[int, Tracks]],
    refine: Callable[[list[tuple[int, Tracks]]], Iterable[tuple[int, Tracks]]] | None,
    steps: Sequence[str] | None,
    warps: FloatArray | None = None,
) -> TrackResults:
    """Return the sequence's tracks, refined by `refine` or the named `steps` (or neither).

    The steps move with the camera's `warps` (those the tracker was given).
    """
    from ..refine import TrackResults, refine_tracks

    if refine is not None:
        return TrackResults.from_frames(refine(list(pairs)))
    results = TrackResults.from_frames(pairs)
    if steps is None:
        return results
    return refine_tracks(results, steps=steps, camera_motion=warps)


def _filtered_results(results: TrackResults, min_box_area: float, shift: int) -> TrackResults:
    """Rows with ``w * h > min_box_area`` (0: all), frames moved back by `shift`."""
    if min_box_area > 0:
        wh = results.boxes[:, 2:] - results.boxes[:, :2]
        results = results.take(wh[:, 0] * wh[:, 1] > min_box_area)
    return results.replace_columns(frames=results.frames - shift) if shift else results


def _camera_motion_warps(
    camera_motion: str | os.PathLike[str] | None,
    min_shift: float = 0.0,
    image_size: tuple[float, float] | None = None,
) -> FloatArray | None:
    """Read the warps (N, 2, 3) of a GMC file, small ones as the identity; None: no file."""
    if camera_motion is None or (isinstance(camera_motion, str)
                                 and camera_motion == "innovations"):
        return None
    from .gmc import read_gmc

    warps = read_gmc(camera_motion)
    if min_shift > 0 and image_size is not None:
        from ..camera_motion import suppress_small_warps

        warps = suppress_small_warps(warps, *image_size, min_shift)
    return warps


def _camera_motion_source(
    camera_motion: str | os.PathLike[str] | None, warps: FloatArray | None
) -> Callable[[int], Any] | None:
    """Map a MOT frame to the ``camera_motion`` argument of its update (None: no CMC)."""
    if camera_motion is None:
        return None
    if warps is None:
        return lambda frame: "innovations"
    from .gmc import warp_into_frame

    return lambda frame: warp_into_frame(warps, frame, camera_motion)


def track_sequence(
    config: ByteTrackConfig | OCSORTConfig,
    detections_path: str | os.PathLike[str],
    output_path: str | os.PathLike[str],
    **options: Any,
) -> SequenceResult:
    """Track one sequence with a new tracker built from `config` (see :func:`track_file`).

    The task function of parallel runs (:mod:`utrack_core.parallel`): a configuration
    pickles, a tracker need not, and every sequence gets a fresh tracker either way.

    Parameters
    ----------
    config : ByteTrackConfig or OCSORTConfig
        The tracker's configuration.
    detections_path, output_path : str or PathLike
        As for :func:`track_file`.
    **options
        Keyword options of :func:`track_file` (``first_frame``, ``last_frame``,
        ``renumber``, ``min_box_area``, ``camera_motion``).

    Returns
    -------
    SequenceResult
    """
    return track_file(build_tracker(config), detections_path, output_path, **options)
