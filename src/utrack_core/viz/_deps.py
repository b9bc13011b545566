"""Lazy imports of the optional drawing libraries (the ``draw`` extra).

``import utrack_core.viz`` needs only NumPy; Pillow and OpenCV are imported by the
functions that use them, and a missing one raises an :class:`ImportError` that says
what to install.
"""

from __future__ import annotations

from types import ModuleType

__all__ = ["DRAW_EXTRA_HINT", "require_cv2", "require_pillow"]

#: How to install the drawing libraries.
DRAW_EXTRA_HINT = "pip install 'utrack-core[draw]'"


def require_pillow() -> tuple[ModuleType, ModuleType, ModuleType]:
    """Return Pillow's ``Image``, ``ImageDraw`` and ``ImageFont`` modules.

    Returns
    -------
    tuple of module
        ``(PIL.Image, PIL.ImageDraw, PIL.ImageFont)``.

    Raises
    ------
    ImportError
        If Pillow is not installed; the message names the ``draw`` extra.
    """
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError as exc:
        raise ImportError(
            f"drawing needs Pillow, which is not installed; install it with {DRAW_EXTRA_HINT}"
        ) from exc
    return Image, ImageDraw, ImageFont


def require_cv2(feature: str) -> ModuleType:
    """Return the ``cv2`` module (OpenCV), needed for reading and writing videos.

    Parameters
    ----------
    feature : str
        What needs it, for the error message (``"reading a video"``).

    Returns
    -------
    module
        ``cv2``.

    Raises
    ------
    ImportError
        If OpenCV is not installed; the message names the ``draw`` extra.
    """
    try:
        import cv2  # type: ignore[import-untyped,unused-ignore]
    except ImportError as exc:
        raise ImportError(
            f"{feature} needs OpenCV, which is not installed; install it with "
            f"{DRAW_EXTRA_HINT} (opencv-python-headless)"
        ) from exc
    module: ModuleType = cv2
    return module
