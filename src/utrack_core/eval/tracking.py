"""Tracking scores with TrackEval: MOTChallenge (MOT15/16/17/20) and BDD100K.

Both functions take data in its everyday layout, hand TrackEval the configuration it
needs, and return an :class:`~utrack_core.eval.results.EvaluationResult`. They need the
optional extra ``pip install 'utrack-core[eval]'`` (TrackEval and SciPy); importing this
module does not.

Metrics: HOTA (with DetA, AssA, ...), CLEAR (MOTA, FP, FN, IDs, ...), Identity (IDF1, ...)
and TrackEval's counts, all at TrackEval's defaults (CLEAR and Identity at IoU 0.5, HOTA
averaged over ``alpha = 0.05 ... 0.95``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal, get_args

from ..errors import UtrackError
from ..parallel import ParallelConfig
from ._mot_checks import check_gt_file, check_result_file, cli_split
from ._scalabel import load_videos, write_trackeval_files
from ._seqinfo import SEQINFO_NAME, find_sequences, read_seqinfo, seqinfo_length
from ._trackeval import evaluate_dataset, import_trackeval, trackeval_errors
from .half_split import FrameSplit, half_split_range, write_half_split_gt
from .results import EvaluationResult

__all__ = [
    "BDD100K_CLASSES",
    "BDD100KClass",
    "MOTBenchmark",
    "evaluate_bdd100k",
    "evaluate_mot_challenge",
]

#: MOTChallenge benchmarks TrackEval knows (selects its preprocessing rules).
MOTBenchmark = Literal["MOT15", "MOT16", "MOT17", "MOT20"]
#: The eight BDD100K tracking classes.
BDD100KClass = Literal[
    "pedestrian", "rider", "car", "bus", "truck", "train", "motorcycle", "bicycle"
]
#: The eight evaluated BDD100K MOT classes, in TrackEval's order.
BDD100K_CLASSES: tuple[str, ...] = get_args(BDD100KClass)


def _suffix_hint(res_root: Path, missing: Sequence[str]) -> str:
    """Point at result files that differ from the missing ones only in the MOT17 detector."""
    from ..io.layout import MOT17_DETECTOR_SUFFIXES

    for name in missing:
        for suffix in MOT17_DETECTOR_SUFFIXES:
            if name.endswith(suffix):
                base = name[: -len(suffix)]
                for alt in MOT17_DETECTOR_SUFFIXES:
                    if (res_root / f"{base}{alt}.txt").is_file():
                        return (
                            f"; {res_root / (base + alt)}.txt exists: MOT17 detector copies "
                            "share one ground truth, so rename the files or track with --gt, "
                            "which names the results after the ground-truth folders"
                        )
    return ""


def evaluate_mot_challenge(
    gt_dir: str | os.PathLike[str],
    results_dir: str | os.PathLike[str],
    *,
    sequences: Sequence[str] | None = None,
    benchmark: MOTBenchmark = "MOT17",
    preprocess: bool = True,
    split: FrameSplit = "all",
    parallel: ParallelConfig | None = None,
) -> EvaluationResult:
    """Score MOTChallenge result files with TrackEval's ``MotChallenge2DBox``.

    Parameters
    ----------
    gt_dir : str or PathLike
        One folder per sequence, ``<seq>/gt/gt.txt`` + ``<seq>/seqinfo.ini`` (the layout of
        ``MOT17/train`` and of :func:`~utrack_core.eval.write_half_split_gt`). Frames in
        ``gt.txt`` run from 1 to ``seqLength``. A ``seqmap.txt`` there is ignored; use
        `sequences` to evaluate a subset.
    results_dir : str or PathLike
        One result file per sequence, ``<seq>.txt``, MOTChallenge rows
        ``frame,id,x,y,w,h,score,-1,-1,-1`` (``x, y`` top-left corner, pixels; frames
        numbered like the gt, or like the split's gt with `split`). Files of other
        sequences are ignored. Nothing is written to this folder or to `gt_dir`.
    sequences : sequence of str, optional
        Sequence folder names to evaluate; default every subfolder of `gt_dir` holding a
        ``seqinfo.ini`` or a ``gt/`` folder.
    benchmark : {"MOT17", "MOT16", "MOT20", "MOT15"}, default "MOT17"
        TrackEval's ``BENCHMARK``: selects the distractor classes (MOT17/16: person on
        vehicle 2, static person 7, distractor 8, reflection 12; MOT20 adds non-MOT
        vehicle 6) and, for MOT15, no preprocessing at all. With `preprocess`, the gt's
        layout must be the benchmark's: 9 columns with a class (MOT16/17/20) or 10 without
        (MOT15); the wrong one changes the scores, so it is refused.
    preprocess : bool, default True
        TrackEval's ``DO_PREPROC``: remove tracker boxes matched (IoU >= 0.5) to distractor
        gt, and ignore gt rows with ``conf == 0`` and non-pedestrian classes. The
        MOTChallenge rules; the reference numbers use it.
    split : {"all", "first_half", "second_half"}, default "all"
        Score results of one half of each sequence (frames renumbered from 1, as
        ``utrack track --split`` writes them) against `gt_dir` holding the *full*
        sequences (``MOT17/train``): the split's ground truth is built with
        :func:`~utrack_core.eval.write_half_split_gt` in a temporary folder, removed
        afterwards, so ``"second_half"`` gives exactly the scores against ByteTrack's
        ``gt_val_half``. See :func:`~utrack_core.eval.half_split_range`.
    parallel : ParallelConfig, optional
        Evaluate the sequences on local worker processes or Ray
        (:mod:`utrack_core.parallel`; the folders, and with `split` the temporary folder of
        this machine, must be visible to the workers); default one after the other in this
        process. Same scores either way.

    Returns
    -------
    EvaluationResult
        Class ``"pedestrian"``; ``combined`` is TrackEval's ``COMBINED_SEQ``,
        ``sequences`` has one entry per sequence. Scores in percent.

    Raises
    ------
    UtrackError
        If a folder, a ``gt.txt``, a ``seqinfo.ini`` or a result file is missing (the
        message lists them), a result file has a frame beyond the sequence (or split), or
        the split of a sequence is empty.
    FormatError
        ``path:line: ...`` if a ``seqinfo.ini`` has no valid ``seqLength``, or a gt or
        result file breaks what TrackEval accepts: a malformed row, an id twice in one
        frame, a negative id, a gt frame beyond ``seqLength``, a gt layout of another
        benchmark (MOT17 gt with ``benchmark="MOT15"`` or the reverse), a gt class outside
        1..13, or a result row whose column 8 (class) is above 1.
    ImportError
        If TrackEval (or SciPy) is not installed; the message says
        ``pip install 'utrack-core[eval]'``.

    Notes
    -----
    Equivalent to TrackEval's ``scripts/run_mot_challenge.py`` with ``BENCHMARK`` as
    given, ``SPLIT_TO_EVAL train``, ``DO_PREPROC`` = `preprocess`, class pedestrian and
    metrics HOTA, CLEAR, Identity; the folder conventions of that script (a split folder,
    ``<tracker>/data/``, a seqmap) are replaced by config keys (``SKIP_SPLIT_FOL``,
    ``TRACKER_SUB_FOLDER``, ``SEQ_INFO``), so no file is copied or linked.

    Examples
    --------
    >>> result = evaluate_mot_challenge("gt_val_half", "results/bytetrack")  # doctest: +SKIP
    >>> print(result.format_table())  # doctest: +SKIP
    >>> result.combined.HOTA, result.combined.IDs  # doctest: +SKIP
    (67.7900305631041, 167)
    """
    if benchmark not in get_args(MOTBenchmark):
        raise UtrackError(
            f"benchmark must be one of {list(get_args(MOTBenchmark))}, got {benchmark!r}"
        )
    gt_root = Path(gt_dir).resolve()
    res_root = Path(results_dir).resolve()
    names = find_sequences(gt_root, sequences)
    lengths: dict[str, int] = {}
    missing_gt: list[str] = []
    for name in names:
        ini = gt_root / name / SEQINFO_NAME
        lengths[name] = seqinfo_length(read_seqinfo(ini), ini)
        if not (gt_root / name / "gt" / "gt.txt").is_file():
            missing_gt.append(str(gt_root / name / "gt" / "gt.txt"))
    if missing_gt:
        raise UtrackError(f"missing ground-truth file(s): {', '.join(missing_gt)}")
    if not res_root.is_dir():
        raise UtrackError(f"results folder {res_root} does not exist or is not a folder")
    missing = [str(res_root / f"{n}.txt") for n in names if not (res_root / f"{n}.txt").is_file()]
    if missing:
        raise UtrackError(
            f"missing result file(s) for {len(missing)} of {len(names)} sequence(s): "
            f"{', '.join(missing)}; the results folder needs one <seq>.txt per ground-truth "
            "sequence (write an empty file for a sequence without tracks, or evaluate a "
            "subset with --sequences)"
            + _suffix_hint(res_root, [n for n in names if not (res_root / f"{n}.txt").is_file()])
        )
    if split not in get_args(FrameSplit):
        raise UtrackError(f"split must be one of {list(get_args(FrameSplit))}, got {split!r}")
    scored = _check_inputs(gt_root, res_root, lengths, benchmark, preprocess, split)
    if res_root.name == "":
        raise UtrackError("results_dir may not be the file-system root")
    trackeval = import_trackeval("evaluate_mot_challenge")
    what = f"{res_root} against {gt_root}" + ("" if split == "all" else f" ({cli_split(split)})")
    if split == "all":
        return _run_mot_challenge(trackeval, gt_root, res_root, scored, benchmark, preprocess,
                                  parallel, what)
    with tempfile.TemporaryDirectory(prefix="utrack-split-gt-") as tmp:
        write_half_split_gt(gt_root, tmp, split=split, sequences=names)
        return _run_mot_challenge(trackeval, Path(tmp), res_root, scored, benchmark, preprocess,
                                  parallel, what)


def _check_inputs(
    gt_root: Path,
    res_root: Path,
    lengths: dict[str, int],
    benchmark: str,
    preprocess: bool,
    split: FrameSplit,
) -> dict[str, int]:
    """Check every gt and result file as TrackEval would, naming file and line.

    TrackEval fails on these with a traceback or a message that names no file. Returns the
    number of frames each sequence is scored on (``seqLength``, or the split's length).
    """
    scored: dict[str, int] = {}
    for name, length in lengths.items():
        ini = gt_root / name / SEQINFO_NAME
        check_gt_file(gt_root / name / "gt" / "gt.txt", length, ini,
                      benchmark=benchmark, preprocess=preprocess)
        if split == "all":
            scored[name] = length
            where = f"seqLength={length} of {ini}"
            hint = (
                "results of a whole sequence are scored against its full ground truth (e.g. "
                "--gt MOT17/train), and results of `utrack track --split second-half` with "
                "--split second-half there"
            )
        else:
            first, last = half_split_range(length, split)
            scored[name] = last - first + 1
            where = (
                f"the {scored[name]} frames of the {cli_split(split)} split of {name} "
                f"(original frames {first}-{last} of seqLength={length}, {ini})"
            )
            hint = (
                f"--split {cli_split(split)} scores results numbered from 1 within that half, "
                "as `utrack track --split` writes them; results of whole sequences need "
                "--split all"
            )
        check_result_file(res_root / f"{name}.txt", scored[name], where, hint)
    return scored


def _run_mot_challenge(
    trackeval: Any,
    gt_root: Path,
    res_root: Path,
    lengths: dict[str, int],
    benchmark: str,
    preprocess: bool,
    parallel: ParallelConfig | None,
    what: str,
) -> EvaluationResult:
    """Run ``MotChallenge2DBox`` on checked inputs (gt folder in TrackEval's layout)."""
    config = {
        "GT_FOLDER": str(gt_root),
        "TRACKERS_FOLDER": str(res_root.parent),
        "OUTPUT_FOLDER": None,
        "TRACKERS_TO_EVAL": [res_root.name],
        "CLASSES_TO_EVAL": ["pedestrian"],
        "BENCHMARK": benchmark,
        "SPLIT_TO_EVAL": "train",
        "INPUT_AS_ZIP": False,
        "PRINT_CONFIG": False,
        "DO_PREPROC": bool(preprocess),
        "TRACKER_SUB_FOLDER": "",
        "OUTPUT_SUB_FOLDER": "",
        "SEQ_INFO": lengths,
        "GT_LOC_FORMAT": "{gt_folder}/{seq}/gt/gt.txt",
        "SKIP_SPLIT_FOL": True,
    }
    with trackeval_errors(trackeval, what):
        dataset = trackeval.datasets.MotChallenge2DBox(config)
        return evaluate_dataset(
            trackeval, dataset, res_root.name, benchmark=benchmark, parallel=parallel, what=what
        )


def evaluate_bdd100k(
    gt: str | os.PathLike[str],
    predictions: str | os.PathLike[str],
    *,
    classes: Sequence[BDD100KClass] | None = None,
    empty_classes: Literal["include", "ignore"] = "include",
    parallel: ParallelConfig | None = None,
) -> EvaluationResult:
    """Score BDD100K box tracking (Scalabel JSON) with TrackEval's ``BDD100K`` dataset.

    Parameters
    ----------
    gt : str or PathLike
        Scalabel labels: one JSON file with the frames of any number of videos (a list of
        frames, or an object with a ``"frames"`` list), or a folder of such ``*.json``
        files. Each frame has ``videoName``, ``frameIndex`` and ``labels`` with ``id``,
        ``category``, ``box2d`` (``x1, y1, x2, y2``, pixels) and ``attributes.crowd``.
    predictions : str or PathLike
        The tracker's output in the same format (``score`` is not used). Every gt video
        needs predictions; frames may be left out (no boxes there); videos not in `gt`
        are ignored.
    classes : sequence of str, optional
        Classes to evaluate; default all eight, ``BDD100K_CLASSES``.
    empty_classes : {"include", "ignore"}, default "include"
        Whether classes with neither gt nor predicted boxes count in the class mean with
        their zero scores (``"include"``: the mean over all evaluated classes, what
        TrackEval's ``Evaluator`` reports as ``cls_comb_cls_av`` and how the official
        BDD100K toolkit averages its ``m`` metrics over the eight classes) or are left
        out (``"ignore"``, TrackEval's ``ignore_empty_classes=True``).
    parallel : ParallelConfig, optional
        Evaluate the videos on local worker processes or Ray (:mod:`utrack_core.parallel`);
        the converted files live in a temporary folder of this machine, so Ray workers
        must share its file system (``ray_address="local"``). Same scores either way.

    Returns
    -------
    EvaluationResult
        ``per_class`` holds each class; ``combined`` the class means over
        ``averaged_classes`` (mHOTA, mMOTA, mIDF1 as ``combined.HOTA`` ...; see
        :meth:`~utrack_core.eval.results.EvaluationResult.m_metrics`);
        ``detection_averaged`` all classes pooled. Sequences are named by ``videoName``.

    Raises
    ------
    UtrackError
        If a file is missing, a gt video has no predictions, or every class is empty.
    FormatError
        If a file is not valid Scalabel JSON (unknown category, missing ``box2d``, a
        predicted frame that is not in the gt, ...); the message names the file and the
        frame record.
    ImportError
        If TrackEval (or SciPy) is not installed; the message says
        ``pip install 'utrack-core[eval]'``.

    Notes
    -----
    TrackEval's BDD100K rules: gt boxes of "other person", "trailer", "other vehicle"
    and crowd boxes are ignore regions, and unmatched predictions lying more than 50 %
    inside one are dropped; no other preprocessing. TrackEval reads the 2020 BDD100K
    JSON (``"index"``, ``attributes.Crowd``), so the Scalabel input is converted to
    that, in a temporary folder that is removed afterwards. The official BDD100K
    toolkit scores with py-motmetrics and its own ignore rules, so its numbers differ
    slightly: on its test video (``track_sample_anns.json`` / ``track_predictions.json``)
    it reports mMOTA 24.32, mIDF1 32.25, overall FP 126, FN 942, IDs 45; this function
    gives mMOTA 24.30, mIDF1 32.23 and, in ``detection_averaged``, FP 129, FN 945, IDs 45.

    Examples
    --------
    >>> r = evaluate_bdd100k("track_sample_anns.json", "track_predictions.json")  # doctest: +SKIP
    >>> r.m_metrics()  # doctest: +SKIP
    """
    if isinstance(classes, str):
        raise UtrackError(f"classes must be a list of class names, got the string {classes!r}")
    chosen = list(BDD100K_CLASSES if classes is None else classes)
    unknown = [c for c in chosen if c not in BDD100K_CLASSES]
    if unknown or not chosen:
        raise UtrackError(
            f"classes must be a non-empty subset of {list(BDD100K_CLASSES)}, got {list(chosen)}"
        )
    if len(set(chosen)) != len(chosen):
        raise UtrackError(f"classes contains duplicates: {chosen}")
    if empty_classes not in ("ignore", "include"):
        raise UtrackError(f"empty_classes must be 'include' or 'ignore', got {empty_classes!r}")
    gt_videos = load_videos(Path(gt), "ground truth")
    pred_videos = load_videos(Path(predictions), "predictions")
    trackeval = import_trackeval("evaluate_bdd100k")
    with tempfile.TemporaryDirectory(prefix="utrack-bdd100k-") as tmp:
        gt_dir = Path(tmp) / "gt"
        tracker = "tracker"
        tracker_dir = Path(tmp) / "trackers" / tracker / "data"
        gt_dir.mkdir()
        tracker_dir.mkdir(parents=True)
        names = write_trackeval_files(gt_videos, pred_videos, gt_dir, tracker_dir)
        config = {
            "GT_FOLDER": str(gt_dir),
            "TRACKERS_FOLDER": str(Path(tmp) / "trackers"),
            "OUTPUT_FOLDER": str(Path(tmp) / "output"),
            "TRACKERS_TO_EVAL": [tracker],
            "CLASSES_TO_EVAL": chosen,
            "INPUT_AS_ZIP": False,
            "PRINT_CONFIG": False,
            "TRACKER_SUB_FOLDER": "data",
            "OUTPUT_SUB_FOLDER": "",
        }
        with trackeval_errors(trackeval, f"{predictions} against {gt}"):
            dataset = trackeval.datasets.BDD100K(config)
            return evaluate_dataset(
                trackeval,
                dataset,
                tracker,
                benchmark="BDD100K",
                display_names=names,
                ignore_empty_classes=empty_classes == "ignore",
                parallel=parallel,
                what=f"{predictions} against {gt}",
            )
