"""Running TrackEval quietly and turning its nested dicts into result objects (private).

TrackEval (JonathonLuiten/TrackEval, MIT, (c) 2020 Jonathon Luiten) is imported lazily,
only inside the functions that need it, so ``import utrack_core.eval`` stays NumPy-only.

We drive TrackEval's own pieces the way its ``Evaluator.evaluate`` does, and nothing
else: ``trackeval.eval.eval_sequence`` per sequence (dataset ``get_raw_seq_data`` and
``get_preprocessed_seq_data``, then each metric's ``eval_sequence``), then each metric's
``combine_sequences`` and, for several classes, ``combine_classes_class_averaged`` and
``combine_classes_det_averaged``. ``Evaluator`` itself is not used because it prints
unconditionally, may write summary files and plots next to the tracker files, appends
to an error log inside the TrackEval package, and sets TrackEval's module-level timing
flag. Whatever TrackEval still prints (config dumps, tracebacks of files it cannot read)
is captured and sent to this module's logger at DEBUG level.

TrackEval 1.3.0 runs unchanged on NumPy 2.x (it uses none of the removed aliases such as
``np.float``), so no compatibility shim is needed.
"""

from __future__ import annotations

import contextlib
import io
import logging
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import UtrackError
from ..parallel import ParallelConfig
from .results import ClassResult, EvaluationResult, TrackingScores

__all__ = ["INSTALL_HINT", "evaluate_dataset", "import_trackeval", "trackeval_errors"]

logger = logging.getLogger(__name__)

#: What to run to get the optional evaluation dependencies.
INSTALL_HINT = "pip install 'utrack-core[eval]'"


def import_trackeval(feature: str) -> Any:
    """Import ``trackeval`` or raise an ImportError that says what to install."""
    try:
        import trackeval
    except ImportError as exc:
        raise ImportError(
            f"{feature} needs the optional dependency TrackEval (PyPI package 'trackeval', "
            f"which also needs SciPy), but importing it failed: {exc}. "
            f"Install the evaluation extra with: {INSTALL_HINT}"
        ) from exc
    return trackeval


def _first_reason(captured: str) -> str:
    """Return the first TrackEvalException message of a printed traceback, on one line."""
    marker = "TrackEvalException: "
    start = captured.find(marker)
    if start < 0:
        return ""
    text = captured[start + len(marker) :]
    for end in ("\n\nDuring handling", "\n\nThe above exception", "\nTraceback"):
        text = text.split(end, 1)[0]
    return " ".join(text.split())


#: Longest TrackEval reason quoted in an error (some list every frame of a sequence).
_MAX_REASON = 240


def _one_line(text: str) -> str:
    """TrackEval's text on one line, cut to :data:`_MAX_REASON` characters."""
    flat = " ".join(text.split())
    return flat if len(flat) <= _MAX_REASON else flat[: _MAX_REASON - 3].rstrip(" ,") + "..."


@contextlib.contextmanager
def trackeval_errors(trackeval: Any, what: str) -> Iterator[None]:
    """Silence TrackEval's printing and turn its exceptions into :class:`UtrackError`.

    ``sys.stdout`` and ``sys.stderr`` are redirected while the block runs, so this is not
    safe to use from several threads at once (neither is TrackEval).

    TrackEval 1.3.0 leaves a file open when it cannot parse a line of it
    (``_BaseDataset._load_simple_text_file``); such handles are closed here, so that a
    bad input file gives one clear error and no stray ``ResourceWarning`` later.
    """
    buffer = io.StringIO()
    try:
        with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(buffer):
            yield
    except trackeval.utils.TrackEvalException as exc:
        _close_files_left_open(exc)
        reason = _one_line(str(exc))
        detail = _first_reason(buffer.getvalue())
        message = f"TrackEval could not evaluate {what}: {reason}"
        if detail and detail != reason:
            message += f" ({_one_line(detail)})"
        raise UtrackError(message) from None
    finally:
        captured = buffer.getvalue()
        if captured:
            logger.debug("TrackEval output while evaluating %s:\n%s", what, captured)


def _close_files_left_open(exc: BaseException) -> None:
    """Close open files held by TrackEval's frames that an exception (or its context) unwound."""
    seen: set[int] = set()
    todo: list[BaseException | None] = [exc]
    while todo:
        err = todo.pop()
        if err is None or id(err) in seen:
            continue
        seen.add(id(err))
        todo += [err.__context__, err.__cause__]
        tb = err.__traceback__
        while tb is not None:
            frame = tb.tb_frame
            if str(frame.f_globals.get("__name__", "")).startswith("trackeval."):
                for value in list(frame.f_locals.values()):
                    if isinstance(value, io.IOBase) and not value.closed:
                        value.close()
            tb = tb.tb_next


def _pct(value: Any) -> float:
    return 100.0 * float(np.mean(value))


def scores_from_trackeval(res: Mapping[str, Mapping[str, Any]]) -> TrackingScores:
    """Convert one ``{metric_name: {field: value}}`` dict of TrackEval to scores."""
    hota, clear, ident, count = res["HOTA"], res["CLEAR"], res["Identity"], res["Count"]
    return TrackingScores(
        HOTA=_pct(hota["HOTA"]),
        DetA=_pct(hota["DetA"]),
        AssA=_pct(hota["AssA"]),
        DetRe=_pct(hota["DetRe"]),
        DetPr=_pct(hota["DetPr"]),
        AssRe=_pct(hota["AssRe"]),
        AssPr=_pct(hota["AssPr"]),
        LocA=_pct(hota["LocA"]),
        MOTA=_pct(clear["MOTA"]),
        MOTP=_pct(clear["MOTP"]),
        IDF1=_pct(ident["IDF1"]),
        IDP=_pct(ident["IDP"]),
        IDR=_pct(ident["IDR"]),
        TP=int(clear["CLR_TP"]),
        FP=int(clear["CLR_FP"]),
        FN=int(clear["CLR_FN"]),
        IDs=int(clear["IDSW"]),
        Frag=int(clear["Frag"]),
        MT=int(clear["MT"]),
        PT=int(clear["PT"]),
        ML=int(clear["ML"]),
        IDTP=int(ident["IDTP"]),
        IDFP=int(ident["IDFP"]),
        IDFN=int(ident["IDFN"]),
        GT_Dets=int(count["GT_Dets"]),
        Dets=int(count["Dets"]),
        GT_IDs=int(count["GT_IDs"]),
        Track_IDs=int(count["IDs"]),
    )


def _is_empty(res: Mapping[str, Mapping[str, Any]]) -> bool:
    """No ground truth and no prediction of this class (TrackEval's ``ignore_empty_classes``)."""
    return int(res["Count"]["GT_Dets"]) + int(res["Count"]["Dets"]) == 0


def _class_mean(
    metrics: Sequence[Any], names: Sequence[str], by_class: Mapping[str, Mapping[str, Any]]
) -> dict[str, Any]:
    return {
        name: metric.combine_classes_class_averaged({c: r[name] for c, r in by_class.items()})
        for metric, name in zip(metrics, names, strict=True)
    }


def _eval_sequence(
    seq: str,
    dataset: Any,
    tracker: str,
    classes: list[str],
    metrics: list[Any],
    names: list[str],
    what: str,
) -> dict[str, Any]:
    """TrackEval's ``eval_sequence`` in a worker, its errors turned into UtrackError there."""
    trackeval = import_trackeval("evaluation")
    with trackeval_errors(trackeval, what):
        result: dict[str, Any] = trackeval.eval.eval_sequence(
            seq, dataset, tracker, classes, metrics, names
        )
    return result


def evaluate_dataset(
    trackeval: Any,
    dataset: Any,
    tracker: str,
    *,
    benchmark: str,
    display_names: Mapping[str, str] | None = None,
    ignore_empty_classes: bool = True,
    parallel: ParallelConfig | None = None,
    what: str | None = None,
) -> EvaluationResult:
    """Evaluate one tracker of a constructed TrackEval dataset with HOTA, CLEAR, Identity.

    Must run inside :func:`trackeval_errors`. ``display_names`` maps TrackEval's sequence
    names to the names reported (default: unchanged). With a parallel `parallel`, the
    sequences are evaluated by :func:`utrack_core.parallel.run_tasks` (TrackEval's own
    per-sequence function on a pickled copy of the dataset, as its ``USE_PARALLEL`` does);
    ``what`` names the data in error messages.
    """
    quiet = {"PRINT_CONFIG": False}
    if what is None:
        what = tracker
    metrics = [
        trackeval.metrics.HOTA(quiet),
        trackeval.metrics.CLEAR({**quiet, "THRESHOLD": 0.5}),
        trackeval.metrics.Identity({**quiet, "THRESHOLD": 0.5}),
        trackeval.metrics.Count(quiet),
    ]
    names = [metric.get_name() for metric in metrics]
    classes = list(dataset.class_list)
    seqs = sorted(dataset.seq_list)
    # res[seq][cls][metric_name][field], exactly as Evaluator.evaluate builds it
    if parallel is None or parallel.backend == "serial":
        res = {
            seq: trackeval.eval.eval_sequence(seq, dataset, tracker, classes, metrics, names)
            for seq in seqs
        }
    else:
        from ..parallel import Task, run_tasks

        tasks = [Task(seq, (seq, dataset, tracker, classes, metrics, names, what)) for seq in seqs]
        done = run_tasks(_eval_sequence, tasks, config=parallel)
        failed = [r for r in done if not r.ok]
        if failed:
            raise UtrackError("; ".join(f"sequence {r.name}: {r.error}" for r in failed))
        res = {r.name: r.value for r in done}
    by_class = {
        cls: {
            name: metric.combine_sequences({seq: res[seq][cls][name] for seq in seqs})
            for metric, name in zip(metrics, names, strict=True)
        }
        for cls in classes
    }
    rename = dict(display_names or {})

    per_class = {
        cls: ClassResult(
            combined=scores_from_trackeval(by_class[cls]),
            sequences={rename.get(s, s): scores_from_trackeval(res[s][cls]) for s in seqs},
        )
        for cls in classes
    }
    if len(classes) == 1:
        only = per_class[classes[0]]
        return EvaluationResult(
            benchmark=benchmark,
            classes=tuple(classes),
            combined=only.combined,
            sequences=only.sequences,
            per_class=per_class,
            averaged_classes=tuple(classes),
        )

    averaged = [c for c in classes if not (ignore_empty_classes and _is_empty(by_class[c]))]
    if not averaged:
        raise UtrackError(
            f"no ground truth and no predictions in any evaluated class ({', '.join(classes)}); "
            "nothing to average"
        )
    combined = _class_mean(metrics, names, {c: by_class[c] for c in averaged})
    pooled = {
        name: metric.combine_classes_det_averaged({c: by_class[c][name] for c in classes})
        for metric, name in zip(metrics, names, strict=True)
    }
    sequences: dict[str, TrackingScores] = {}
    for seq in seqs:
        present = [c for c in averaged if not (ignore_empty_classes and _is_empty(res[seq][c]))]
        chosen = present or averaged
        sequences[rename.get(seq, seq)] = scores_from_trackeval(
            _class_mean(metrics, names, {c: res[seq][c] for c in chosen})
        )
    return EvaluationResult(
        benchmark=benchmark,
        classes=tuple(classes),
        combined=scores_from_trackeval(combined),
        sequences=sequences,
        per_class=per_class,
        averaged_classes=tuple(averaged),
        detection_averaged=scores_from_trackeval(pooled),
    )
