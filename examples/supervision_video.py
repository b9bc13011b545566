"""Track people in a video with UncertaintyTrack and draw them with supervision.

video -> probyolox detections (boxes + 4x4 covariances) -> an UncertaintyTrack tracker
-> ``utrack_core.io.adapters.to_supervision`` -> supervision's annotators -> annotated video.

Run from the repository root (data in ../shared or $UTRACK_SHARED_DIR; needs ``pip install
-e ".[draw]" -e packages/probyolox supervision``)::

    python examples/supervision_video.py --frames 1:200 --output pets09_tracked.mp4
    python examples/supervision_video.py --tracker ut-ocsort --config tracker.toml

Any other detector plugs in at the marked line: build ``utrack_core.Detections`` from its
boxes with ``utrack_core.io.adapters`` (``from_supervision(sv.Detections.from_...)``,
``from_ultralytics(model(frame)[0])``, ``from_numpy(rows)``); without covariances the
uncertainty extensions fall back to the base tracker's behaviour.

``--frames`` counts as every command does: MOT frame numbers from 1, ``A:B`` inclusive
(``1:200`` is the first 200 frames), ``A``, ``A:`` or ``:B``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("UTRACK_SHARED_DIR", ROOT.parent / "shared"))
VIDEO = SHARED / "data" / "opencv-samples" / "vtest.avi"


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line (see ``--help``)."""
    from utrack_core.io.runner import TRACKER_NAMES

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--video", type=Path, default=VIDEO, help="input video (default: vtest.avi)")
    p.add_argument("--checkpoint", default="pets09-person",
                   help="probyolox checkpoint file or bundled name (default: pets09-person)")
    p.add_argument("--tracker", choices=TRACKER_NAMES,
                   help="default: the --config file's tracker, else ut-bytetrack")
    p.add_argument("--config", type=Path, metavar="FILE",
                   help="TOML tracker config (as for `utrack track --config`)")
    p.add_argument("--frames", default="1:100",
                   help="video frames A:B from 1, inclusive, as in MOT files and every "
                   "command (A, A:B, A: or :B; default 1:100)")
    p.add_argument("--output", type=Path, default=Path("supervision_tracks.mp4"),
                   help="annotated video, .mp4 or .avi (written atomically)")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Detect, track and annotate the frames; print a one-line summary; return 0 on success."""
    from utrack_core.cli.conventions import check_frames_available, parse_frames

    args = parse_args(argv)
    if not args.video.is_file():
        print(f"{args.video}: no such video (the default lives in the shared data folder, "
              "../shared or $UTRACK_SHARED_DIR; or pass --video)", file=sys.stderr)
        return 1
    import supervision as sv

    info = sv.VideoInfo.from_video_path(str(args.video))  # size, frame rate, frame count
    try:  # the same frame numbers as every command, checked against the video
        available = (1, info.total_frames) if info.total_frames else None
        first, last = check_frames_available(parse_frames(args.frames), available, args.video.name)
    except ValueError as exc:
        print(f"supervision_video: error: {exc}", file=sys.stderr)
        return 2

    from probyolox import Detector
    from probyolox.sources import open_source
    from utrack_core.io.adapters import to_supervision
    from utrack_core.io.config_toml import config_from_toml
    from utrack_core.io.runner import build_tracker, tracker_config
    from utrack_core.viz import VideoWriter

    if args.config is not None:  # --tracker, when given, wins over the file's tracker key
        config = config_from_toml(args.config, tracker=args.tracker)
    else:
        config = tracker_config(args.tracker or "ut-bytetrack")
    tracker = build_tracker(config)
    detector = Detector.from_checkpoint(args.checkpoint)
    by_track = sv.ColorLookup.TRACK  # one colour per track id (the default is per class)
    boxes = sv.BoxAnnotator(thickness=2, color_lookup=by_track)
    labels = sv.LabelAnnotator(text_scale=0.4, text_padding=2, color_lookup=by_track)
    traces = sv.TraceAnnotator(trace_length=30, color_lookup=by_track)
    frames = ids = 0
    with open_source(args.video) as source, VideoWriter(
        args.output, info.width, info.height, info.fps or 7.0
    ) as writer:
        # frame f (from 1) is position f - 1; `last` is inclusive, so it is the stop position
        for _, image in source.frames(first - 1, last):  # BGR uint8 (h, w, 3)
            # any detector: utrack_core.Detections, (N, 4) xyxy boxes, (N, 4, 4) covariances
            detections = detector.detect(image)[0]
            tracks = tracker.update(detections)
            # tracker_id, confidence (a newborn track's from its detection), data["covariance"]
            sv_tracks = to_supervision(tracks, detections=detections)
            text = [f"#{t} {s:.2f}" for t, s in zip(sv_tracks.tracker_id,
                                                     sv_tracks.confidence, strict=True)]
            frame = boxes.annotate(image.copy(), sv_tracks)
            frame = labels.annotate(frame, sv_tracks, labels=text)
            frame = traces.annotate(frame, sv_tracks)
            writer.write(frame[..., ::-1])  # VideoWriter takes RGB
            frames += 1
            ids = max(ids, int(tracks.ids.max(initial=0)))
    print(f"{frames} frames, {ids} track ids -> {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
