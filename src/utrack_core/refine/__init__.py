"""Offline refinement of finished tracks: stitching, gap filling and smoothing.

For users who track files rather than live streams (``utrack track --offline``,
``docs/offline.md``). Everything works on one sequence's finished output, a
:class:`TrackResults`:

* :func:`stitch_tracks` links a track that ends to one born later when the first's forward
  prediction and the second's backward prediction agree (Mahalanobis distance with both
  covariances, one-to-one by the Hungarian method);
* :func:`interpolate_tracks` fills short gaps linearly with the rules of ByteTrack's
  ``tools/interpolation.py``;
* :func:`smooth_tracks` runs a Kalman (Rauch-Tung-Striebel) smoother with ByteTrack's motion
  model over every track, filling short gaps, with covariances;
* :func:`refine_tracks` applies the chosen steps in order;
* :mod:`utrack_core.refine.native` reads and writes track results with covariances.

Each step takes the camera's per-frame warps (``camera_motion=``, a GMC file's lines) to
move with a moving camera; without them (or with identities) it works in image pixels.

NumPy only; the Hungarian method comes from :func:`utrack_core.matching.hungarian`.
"""

from __future__ import annotations

from ._results import ORIGIN_FILLED, ORIGIN_TRACKER, TrackResults
from .config import RECOMMENDED_STEPS, STEPS, MeasurementSource, RefineConfig, Step
from .interpolate import interpolate_tracks
from .pipeline import parse_steps, refine_frames, refine_tracks
from .smooth import smooth_tracks
from .stitch import stitch_cost, stitch_tracks

__all__ = [
    "ORIGIN_FILLED",
    "ORIGIN_TRACKER",
    "RECOMMENDED_STEPS",
    "STEPS",
    "MeasurementSource",
    "RefineConfig",
    "Step",
    "TrackResults",
    "interpolate_tracks",
    "parse_steps",
    "refine_frames",
    "refine_tracks",
    "smooth_tracks",
    "stitch_cost",
    "stitch_tracks",
]
