"""Letterboxing images for the network, and mapping boxes and covariances back.

Pixel convention (used everywhere in ``probyolox``): **continuous image coordinates**, x to
the right and y down, with the origin at the top-left *corner* of the top-left pixel; pixel
``(row i, column j)`` covers ``[j, j + 1) x [i, i + 1)`` and its centre is ``(j + 0.5,
i + 0.5)``. A box around the whole ``w x h`` image is ``(0, 0, w, h)``.

Letterbox as the official YOLOX ``preproc`` (``yolox/data/data_augment.py``, Apache-2.0):
``r = min(H / h, W / w)``, resize to ``(int(h r), int(w r))`` with bilinear interpolation,
paste at the **top-left** of an ``H x W`` canvas filled with 114, keep BGR and 0-255 (no
normalisation). We resize with ``torch.nn.functional.interpolate(mode="bilinear",
align_corners=False)`` and round to integers, which is the half-pixel-centre bilinear map
OpenCV's ``INTER_LINEAR`` uses (values may differ by one grey level from OpenCV's
fixed-point arithmetic). That map is a pure scaling of continuous coordinates, so a point
``x`` of the original lands at ``x * sx`` with ``sx = resized_w / w`` (``sy`` likewise).
Deviation from the official code: boxes are mapped back with these exact per-axis factors
instead of ``1 / r`` (they differ when ``w r`` is not an integer).

Covariances map with the same linear map: ``S_orig = D S D``, ``D = diag(1/sx, 1/sy, 1/sx,
1/sy)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["PAD_VALUE", "LetterboxGeometry", "letterbox", "letterbox_batch", "letterbox_geometry"]

#: Fill value of the letterbox canvas (official ``preproc``).
PAD_VALUE = 114.0


@dataclass(frozen=True)
class LetterboxGeometry:
    """How one image was placed on the network canvas.

    Attributes
    ----------
    original_size : (int, int)
        ``(h, w)`` of the original image, pixels.
    input_size : (int, int)
        ``(H, W)`` of the network input.
    resized_size : (int, int)
        ``(h', w')`` of the resized image on the canvas.
    offset : (int, int)
        ``(top, left)`` of the resized image on the canvas; ``(0, 0)`` for the official
        top-left letterbox.
    """

    original_size: tuple[int, int]
    input_size: tuple[int, int]
    resized_size: tuple[int, int]
    offset: tuple[int, int] = (0, 0)

    @property
    def scale(self) -> tuple[float, float]:
        """``(sx, sy)``: input pixels per original pixel along x and y."""
        return (
            self.resized_size[1] / self.original_size[1],
            self.resized_size[0] / self.original_size[0],
        )

    def _affine(self, like: Tensor) -> tuple[Tensor, Tensor]:
        sx, sy = self.scale
        top, left = self.offset
        scale = torch.tensor([sx, sy, sx, sy], dtype=like.dtype, device=like.device)
        shift = torch.tensor([left, top, left, top], dtype=like.dtype, device=like.device)
        return scale, shift

    def boxes_to_original(self, boxes: Tensor) -> Tensor:
        """Tensor[..., 4] xyxy network-input pixels -> original-image pixels."""
        scale, shift = self._affine(boxes)
        return (boxes - shift) / scale

    def boxes_to_input(self, boxes: Tensor) -> Tensor:
        """Tensor[..., 4] xyxy original-image pixels -> network-input pixels."""
        scale, shift = self._affine(boxes)
        return boxes * scale + shift

    def covariances_to_original(self, covariances: Tensor) -> Tensor:
        """Tensor[..., 4, 4] (pixels^2, network input) -> original image: ``D S D``."""
        scale, _ = self._affine(covariances)
        d = 1.0 / scale
        out = covariances * d.unsqueeze(-1) * d.unsqueeze(-2)
        return 0.5 * (out + out.transpose(-1, -2))  # exactly symmetric despite rounding

    def covariances_to_input(self, covariances: Tensor) -> Tensor:
        """Tensor[..., 4, 4] original-image pixels^2 -> network input (inverse of the above)."""
        scale, _ = self._affine(covariances)
        out = covariances * scale.unsqueeze(-1) * scale.unsqueeze(-2)
        return 0.5 * (out + out.transpose(-1, -2))


def letterbox_geometry(
    original_size: tuple[int, int], input_size: tuple[int, int]
) -> LetterboxGeometry:
    """Official top-left letterbox geometry of an ``(h, w)`` image on an ``(H, W)`` canvas.

    Examples
    --------
    >>> g = letterbox_geometry((576, 768), (416, 416))
    >>> g.resized_size, g.scale
    ((312, 416), (0.5416666666666666, 0.5416666666666666))
    """
    h, w = (int(v) for v in original_size)
    big_h, big_w = (int(v) for v in input_size)
    if h <= 0 or w <= 0:
        raise ValueError(f"original_size must be positive (h, w), got {original_size}")
    if big_h <= 0 or big_w <= 0:
        raise ValueError(f"input_size must be positive (H, W), got {input_size}")
    r = min(big_h / h, big_w / w)
    new_h, new_w = max(int(h * r), 1), max(int(w * r), 1)
    return LetterboxGeometry((h, w), (big_h, big_w), (new_h, new_w))


def _as_chw(image: npt.NDArray[np.uint8] | Tensor, color_order: str) -> Tensor:
    if isinstance(image, np.ndarray):
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"image must be an (H, W, 3) array, got shape {image.shape}")
        if image.dtype != np.uint8:
            raise ValueError(f"image must be uint8 (0-255), got {image.dtype}")
        tensor = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1)
    elif isinstance(image, Tensor):
        if image.ndim != 3 or image.shape[0] != 3:
            raise ValueError(f"image tensor must have shape (3, H, W), got {tuple(image.shape)}")
        tensor = image
    else:
        raise TypeError(
            f"image must be a numpy array or a torch tensor, got {type(image).__name__}"
        )
    if color_order == "rgb":
        tensor = tensor.flip(0)
    elif color_order != "bgr":
        raise ValueError(f"color_order must be 'bgr' or 'rgb', got {color_order!r}")
    return tensor


def letterbox(
    image: npt.NDArray[np.uint8] | Tensor,
    input_size: tuple[int, int],
    *,
    color_order: str = "bgr",
    device: torch.device | str | None = None,
) -> tuple[Tensor, LetterboxGeometry]:
    """Letterbox one image for the network (official YOLOX preprocessing).

    Parameters
    ----------
    image : ndarray of uint8, shape (h, w, 3), or Tensor[3, h, w]
        The image, 0-255; arrays in OpenCV's ``(h, w, 3)`` layout, tensors channel-first.
    input_size : (int, int)
        Network input ``(H, W)``.
    color_order : {"bgr", "rgb"}
        Channel order of `image`; the network wants BGR (official training order).
    device : torch.device or str, optional
        Where to resize (default: the image tensor's device, CPU for arrays).

    Returns
    -------
    Tensor[3, H, W] of float32
        BGR, 0-255 integers as floats, padded with 114.
    LetterboxGeometry
        To map detections back to the original image.
    """
    chw = _as_chw(image, color_order)
    if device is not None:
        chw = chw.to(device)
    geometry = letterbox_geometry((int(chw.shape[1]), int(chw.shape[2])), input_size)
    new_h, new_w = geometry.resized_size
    img = chw.to(torch.float32).unsqueeze(0)
    if (new_h, new_w) != geometry.original_size:
        img = F.interpolate(img, size=(new_h, new_w), mode="bilinear", align_corners=False)
        img = img.round_().clamp_(0.0, 255.0)
    canvas = img.new_full((1, 3, *geometry.input_size), PAD_VALUE)
    canvas[:, :, :new_h, :new_w] = img
    return canvas[0], geometry


def letterbox_batch(
    images: Sequence[npt.NDArray[np.uint8] | Tensor],
    input_size: tuple[int, int],
    *,
    color_order: str = "bgr",
    device: torch.device | str | None = None,
) -> tuple[Tensor, list[LetterboxGeometry]]:
    """:func:`letterbox` every image (sizes may differ) and stack: ``Tensor[B, 3, H, W]``."""
    if len(images) == 0:
        raise ValueError("images is empty")
    out = [letterbox(im, input_size, color_order=color_order, device=device) for im in images]
    return torch.stack([t for t, _ in out]), [g for _, g in out]
