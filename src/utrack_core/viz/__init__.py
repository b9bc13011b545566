"""Pictures: detections, 95 % corner ellipses, relaxed boxes, tracks, errors, uncertainty plots.

Not imported by ``utrack_core`` itself. ``import utrack_core.viz`` needs only NumPy; the
drawing functions need Pillow and the video sources OpenCV, both from the optional extra
``pip install 'utrack-core[draw]'``, imported when first used (a missing one raises an
:class:`ImportError` naming the extra). Images are NumPy arrays of shape (H, W, 3),
dtype uint8, RGB; coordinates are pixels, x right, y down, boxes xyxy. The command line
is ``utrack show``; see ``docs/pictures.md``.
"""

from __future__ import annotations

from . import colors
from .colors import id_color
from .draw import (
    ImageArray,
    blank_image,
    draw_boxes,
    draw_caption,
    draw_corner_ellipses,
    draw_errors,
    draw_legend,
    draw_relaxed_boxes,
    draw_tracks,
    track_trails,
)
from .errors import (
    CLEAR_IOU_THRESHOLD,
    MOT17_DISTRACTOR_CLASSES,
    MOT_PEDESTRIAN_CLASSES,
    ErrorCounts,
    FrameErrors,
    clear_frame_errors,
    count_errors,
)
from .media import VIDEO_EXTENSIONS, check_video_file
from .plot import UncertaintyPoints, plot_uncertainty, uncertainty_points
from .render import VideoWriter, encode_png, render_frame, resize_image, write_png
from .sources import BlankFrames, FrameSource, ImageFolderFrames, VideoFrames

__all__ = [
    "CLEAR_IOU_THRESHOLD",
    "MOT17_DISTRACTOR_CLASSES",
    "MOT_PEDESTRIAN_CLASSES",
    "BlankFrames",
    "ErrorCounts",
    "FrameErrors",
    "FrameSource",
    "ImageArray",
    "ImageFolderFrames",
    "VIDEO_EXTENSIONS",
    "UncertaintyPoints",
    "VideoFrames",
    "VideoWriter",
    "blank_image",
    "check_video_file",
    "clear_frame_errors",
    "colors",
    "count_errors",
    "draw_boxes",
    "draw_caption",
    "draw_corner_ellipses",
    "draw_errors",
    "draw_legend",
    "draw_relaxed_boxes",
    "draw_tracks",
    "encode_png",
    "id_color",
    "plot_uncertainty",
    "render_frame",
    "resize_image",
    "track_trails",
    "uncertainty_points",
    "write_png",
]
