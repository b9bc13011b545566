"""Training data: datasets, seeded augmentation, letterbox, a process-aware batch sampler.

Datasets give :class:`Sample` (a BGR ``uint8`` image, its xyxy boxes in pixels of that
image, and class ids):

* :class:`MOTChallengeDataset`: a video or an image folder plus a MOTChallenge ``gt.txt``
  (frame position ``i`` of the source is gt frame ``i + 1``), with a class selection and a
  visibility threshold; MOT15/16/17/20 files;
* :class:`COCODataset`: COCO-format JSON (how BDD100K and MOT17 are usually converted for
  YOLOX training, e.g. ByteTrack's ``convert_mot17_to_coco.py``);
* :class:`InMemoryDataset`: arrays you already hold (tests, custom data).

:class:`TrainingSet` turns a dataset into network inputs with YOLOX's ``TrainTransform``
(colour jitter in HSV, horizontal flip, the top-left letterbox of inference) and,
optionally, ``MosaicDetection`` (four images around a random centre, then a random
rotation, scale, shear and translation). Every random choice comes from
``numpy.random.default_rng([seed, epoch, index])``, so a sample depends only on these three
numbers: not on the worker, the process or the order in which samples are drawn.

:class:`EpochBatchSampler` cuts a seeded permutation of the dataset into global batches of
``batch_size`` and gives process ``r`` of ``W`` the slice ``[r b, (r + 1) b)`` of each,
``b = batch_size / W``: W processes together see exactly the batches one process would.

OpenCV (``opencv-python-headless``) is needed for the colour jitter, for the mosaic and for
reading images; it is imported when first used.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import torch
from torch import Tensor

from ..errors import ConfigError, SourceError
from ..letterbox import PAD_VALUE, letterbox
from .config import AugmentConfig

__all__ = [
    "COCODataset",
    "DetectionDataset",
    "EpochBatchSampler",
    "InMemoryDataset",
    "MOTChallengeDataset",
    "Sample",
    "TrainingSet",
    "collate",
    "flip_horizontal",
    "hsv_jitter",
    "mosaic",
]

logger = logging.getLogger(__name__)

Image = npt.NDArray[np.uint8]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: MOTChallenge pedestrian class (MOT16/17/20 gt column 8).
MOT_PEDESTRIAN = 1
#: Mosaic box filter (YOLOX ``box_candidates``): minimum kept fraction of the area and
#: maximum aspect ratio after the random affine.
MOSAIC_MIN_AREA_RATIO = 0.1
MOSAIC_MAX_ASPECT = 20.0


def _cv2() -> Any:
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "training augmentation and image reading need OpenCV: "
            "pip install opencv-python-headless"
        ) from exc
    return cv2


@dataclass(frozen=True)
class Sample:
    """One training image with its boxes.

    Attributes
    ----------
    image : ndarray of uint8, shape (h, w, 3)
        BGR.
    boxes : ndarray of float64, shape (K, 4)
        xyxy pixels of `image` (continuous coordinates, origin at the top-left corner),
        clipped to the image.
    labels : ndarray of int64, shape (K,)
        Class ids in ``[0, num_classes)``.
    """

    image: Image
    boxes: FloatArray
    labels: IntArray


def _make_sample(image: Image, boxes: Any, labels: Any, *, where: str) -> Sample:
    if image is None or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise SourceError(f"{where}: expected a (h, w, 3) uint8 BGR image")
    h, w = image.shape[:2]
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4).copy()
    lab = np.asarray(labels, dtype=np.int64).reshape(-1)
    if len(lab) != len(b):
        raise ValueError(f"{where}: {len(b)} boxes but {len(lab)} labels")
    if not np.isfinite(b).all():
        raise ValueError(f"{where}: boxes contain NaN or inf")
    b[:, 0::2] = b[:, 0::2].clip(0.0, w)
    b[:, 1::2] = b[:, 1::2].clip(0.0, h)
    keep = (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])
    return Sample(image, b[keep], lab[keep])


class DetectionDataset(Protocol):
    """What :class:`TrainingSet` needs: a length, random access and class names."""

    class_names: tuple[str, ...]

    def __len__(self) -> int:
        """Number of images."""
        ...

    def load(self, index: int) -> Sample:
        """Image `index` with its boxes."""
        ...


class InMemoryDataset:
    """Images and boxes held in memory.

    Parameters
    ----------
    images : sequence of ndarray of uint8, shape (h, w, 3)
        BGR images.
    boxes : sequence of array_like, shape (K_i, 4)
        xyxy pixel boxes per image.
    labels : sequence of array_like, shape (K_i,)
        Class ids per image.
    class_names : sequence of str
        Names in id order.
    """

    def __init__(
        self,
        images: Sequence[Image],
        boxes: Sequence[Any],
        labels: Sequence[Any],
        class_names: Sequence[str],
    ) -> None:
        if not len(images) == len(boxes) == len(labels):
            raise ValueError(
                f"got {len(images)} images, {len(boxes)} box arrays and {len(labels)} label arrays"
            )
        self.class_names = tuple(class_names)
        self._samples = [
            _make_sample(np.asarray(im), b, lab, where=f"image {i}")
            for i, (im, b, lab) in enumerate(zip(images, boxes, labels, strict=True))
        ]
        for i, s in enumerate(self._samples):
            if len(s.labels) and (s.labels.min() < 0 or s.labels.max() >= len(self.class_names)):
                raise ValueError(f"image {i}: labels outside [0, {len(self.class_names)})")

    def __len__(self) -> int:
        """Number of images."""
        return len(self._samples)

    def load(self, index: int) -> Sample:
        """Image `index` with its boxes."""
        return self._samples[index]


class MOTChallengeDataset:
    """A MOTChallenge sequence: video or image folder + ``gt/gt.txt``.

    Parameters
    ----------
    source : str or PathLike
        Video file (decoded once and kept in memory, about ``h * w * 3`` bytes a frame) or
        folder of images in name order (read when used).
    gt_path : str or PathLike
        ``gt.txt`` (9 columns MOT16/17/20 or 10 columns MOT15). Source position ``i`` is gt
        frame ``i + 1``.
    frames : (int, int or None), optional
        0-based source positions ``[start, stop)`` to use; default all.
    classes : sequence of int or None
        MOTChallenge class ids to train on, mapped to model classes ``0, 1, ...`` in this
        order; default ``(1,)``: pedestrians, model class 0. Rows without a class (MOT15,
        class column ``-1``) count as the first class. ``None``: every row is class 0.
    min_visibility : float
        Drop rows with visibility below this (MOT16/17/20; MOT15 has none and keeps all).
    include_ignored : bool
        Also train on rows with ``conf == 0`` (not targets for the evaluators); default no.
    class_names : sequence of str, optional
        Model class names, default ``("person",)`` for one class.
    """

    def __init__(
        self,
        source: str | os.PathLike[str],
        gt_path: str | os.PathLike[str],
        *,
        frames: tuple[int, int | None] | None = None,
        classes: Sequence[int] | None = (MOT_PEDESTRIAN,),
        min_visibility: float = 0.0,
        include_ignored: bool = False,
        class_names: Sequence[str] | None = None,
    ) -> None:
        from utrack_core.io import read_mot_ground_truth

        from ..sources import open_source

        if not 0.0 <= min_visibility <= 1.0:
            raise ConfigError(f"min_visibility must lie in [0, 1], got {min_visibility}")
        self.source = Path(source)
        self.gt_path = Path(gt_path)
        class_list = None if classes is None else [int(c) for c in classes]
        n_classes = 1 if class_list is None else len(class_list)
        if class_list is not None and not class_list:
            raise ConfigError("classes must name at least one MOTChallenge class")
        if class_names is None:
            class_names = (
                ("person",) if n_classes == 1 else tuple(f"class_{c}" for c in class_list or [])
            )
        self.class_names = tuple(class_names)
        if len(self.class_names) != n_classes:
            raise ConfigError(f"{len(self.class_names)} class names for {n_classes} classes")
        start, stop = frames if frames is not None else (0, None)
        self._src: Any = open_source(self.source)
        total = len(self._src)
        if total and (start >= total or (stop is not None and stop > total)):
            raise SourceError(
                f"frames {start + 1}-{total if stop is None else stop} are not all in "
                f"{self.source}, which has frames 1-{total}; choose frames inside that range"
            )
        stop = total if stop is None else stop
        if stop <= start:
            raise SourceError(f"{self.source}: empty frame range [{start}, {stop})")
        self.positions = list(range(start, stop))
        gt = dict(read_mot_ground_truth(self.gt_path, frames={p + 1 for p in self.positions}))
        self._targets: list[tuple[FloatArray, IntArray]] = []
        for p in self.positions:
            ann = gt.get(p + 1)
            if ann is None:
                self._targets.append((np.zeros((0, 4)), np.zeros(0, dtype=np.int64)))
                continue
            keep = np.ones(len(ann.boxes), dtype=bool)
            if not include_ignored:
                keep &= ~np.asarray(ann.ignore, dtype=bool)
            vis = np.asarray(ann.visibility, dtype=np.float64)
            keep &= (vis < 0) | (vis >= min_visibility)
            labels = np.asarray(ann.labels, dtype=np.int64)
            if class_list is None:
                mapped = np.zeros(len(labels), dtype=np.int64)
            else:
                lookup = {c: k for k, c in enumerate(class_list)}
                mapped = np.array(
                    [0 if lab == -1 else lookup.get(int(lab), -1) for lab in labels],
                    dtype=np.int64,
                )
                keep &= mapped >= 0
            self._targets.append((np.asarray(ann.boxes)[keep], mapped[keep]))
        self._cache: list[Image] | None = None
        if self._src.identity()["kind"] == "video":
            self._cache = [image for _, image in self._src.frames(start, stop)]
            self._src.close()
            self._src = None  # the frames are in memory; nothing to pickle for workers
            if len(self._cache) != len(self.positions):
                raise SourceError(
                    f"{self.source}: decoded {len(self._cache)} frames of {len(self.positions)}"
                )
        logger.info(
            "%s: %d frames, %d boxes", self.source, len(self), sum(len(b) for b, _ in self._targets)
        )

    def __len__(self) -> int:
        """Number of frames."""
        return len(self.positions)

    def load(self, index: int) -> Sample:
        """Frame `index` (0 = the first of `frames`) with its boxes."""
        if self._cache is not None:
            image = self._cache[index]
        else:
            position = self.positions[index]
            image = next(iter(self._src.frames(position, position + 1)))[1]
        boxes, labels = self._targets[index]
        return _make_sample(image, boxes, labels, where=f"{self.source} frame {index}")


def _read_image(path: Path) -> Image:
    cv2 = _cv2()
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise SourceError(f"cannot read image {path}")
    return np.ascontiguousarray(image)


class COCODataset:
    """Images and boxes of a COCO-format JSON file.

    Parameters
    ----------
    annotations : str or PathLike
        JSON with ``images`` (``id``, ``file_name``), ``annotations`` (``image_id``,
        ``bbox = [x, y, w, h]`` pixels, ``category_id``, optional ``iscrowd``) and
        ``categories`` (``id``, ``name``).
    image_root : str or PathLike
        Folder that ``file_name`` is relative to.
    categories : sequence of str or int, optional
        Category names or ids to train on, mapped to model classes in this order; default
        every category in id order.
    include_crowd : bool
        Train on ``iscrowd`` boxes too (YOLOX skips them; default no).
    """

    def __init__(
        self,
        annotations: str | os.PathLike[str],
        image_root: str | os.PathLike[str],
        *,
        categories: Sequence[str | int] | None = None,
        include_crowd: bool = False,
    ) -> None:
        self.annotations = Path(annotations)
        self.image_root = Path(image_root)
        try:
            data = json.loads(self.annotations.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SourceError(f"cannot read COCO annotations {self.annotations}: {exc}") from None
        if not isinstance(data, Mapping) or not {"images", "annotations", "categories"} <= set(
            data
        ):
            raise SourceError(
                f"{self.annotations}: a COCO file needs 'images', 'annotations' and "
                "'categories' lists"
            )
        cats = sorted(data["categories"], key=lambda c: int(c["id"]))
        by_name = {str(c["name"]).lower(): int(c["id"]) for c in cats}
        ids = {int(c["id"]): str(c["name"]) for c in cats}
        if categories is None:
            chosen = list(ids)
        else:
            chosen = []
            for item in categories:
                if isinstance(item, int) or str(item).isdigit():
                    cid = int(item)
                else:
                    cid = by_name.get(str(item).lower(), -1)
                if cid not in ids:
                    raise ConfigError(
                        f"unknown COCO category {item!r} in {self.annotations} "
                        f"(known: {', '.join(ids.values())})"
                    )
                chosen.append(cid)
        if not chosen:
            raise ConfigError(f"{self.annotations} defines no categories")
        lookup = {cid: k for k, cid in enumerate(chosen)}
        self.class_names = tuple(ids[c] for c in chosen)
        boxes: dict[int, list[list[float]]] = {}
        labels: dict[int, list[int]] = {}
        for ann in data["annotations"]:
            cid = int(ann["category_id"])
            if cid not in lookup or (ann.get("iscrowd", 0) and not include_crowd):
                continue
            x, y, w, h = (float(v) for v in ann["bbox"])
            if w <= 0 or h <= 0:
                continue
            image_id = int(ann["image_id"])
            boxes.setdefault(image_id, []).append([x, y, x + w, y + h])
            labels.setdefault(image_id, []).append(lookup[cid])
        self.images = sorted(data["images"], key=lambda im: int(im["id"]))
        self._boxes = [
            np.array(boxes.get(int(im["id"]), []), dtype=np.float64).reshape(-1, 4)
            for im in self.images
        ]
        self._labels = [
            np.array(labels.get(int(im["id"]), []), dtype=np.int64) for im in self.images
        ]

    def __len__(self) -> int:
        """Number of images."""
        return len(self.images)

    def load(self, index: int) -> Sample:
        """Image `index` (in image-id order) with its boxes."""
        path = self.image_root / str(self.images[index]["file_name"])
        return _make_sample(
            _read_image(path), self._boxes[index], self._labels[index], where=str(path)
        )


# --- augmentation -------------------------------------------------------------------------


def hsv_jitter(image: Image, rng: np.random.Generator, gains: Sequence[float]) -> Image:
    """YOLOX ``augment_hsv``: shift H (mod 180), S and V by random integer amounts.

    Each channel is shifted with probability 1/2 by ``uniform(-1, 1) * gain`` (truncated
    to an integer), in OpenCV's 8-bit HSV units. Returns a new BGR ``uint8`` image.
    """
    cv2 = _cv2()
    shifts = rng.uniform(-1.0, 1.0, 3) * np.asarray(gains, dtype=np.float64)
    shifts = (shifts * rng.integers(0, 2, 3)).astype(np.int16)
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV).astype(np.int16)
    hsv[..., 0] = (hsv[..., 0] + shifts[0]) % 180
    hsv[..., 1] = np.clip(hsv[..., 1] + shifts[1], 0, 255)
    hsv[..., 2] = np.clip(hsv[..., 2] + shifts[2], 0, 255)
    out: Image = cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2BGR)
    return out


def flip_horizontal(image: Image, boxes: FloatArray) -> tuple[Image, FloatArray]:
    """Mirror an image and its xyxy boxes: ``x -> w - x`` in continuous coordinates."""
    w = image.shape[1]
    flipped = boxes.copy()
    flipped[:, 0] = w - boxes[:, 2]
    flipped[:, 2] = w - boxes[:, 0]
    return np.ascontiguousarray(image[:, ::-1]), flipped


def _affine_matrix(
    rng: np.random.Generator, canvas: tuple[int, int], target: tuple[int, int], cfg: AugmentConfig
) -> FloatArray:
    """3x3: centre the canvas, rotate + scale, shear, move to the target centre +- translate."""
    (ch, cw), (th, tw) = canvas, target
    centre = np.array([[1.0, 0, -cw / 2], [0, 1, -ch / 2], [0, 0, 1]])
    angle = math.radians(rng.uniform(-cfg.degrees, cfg.degrees))
    scale = rng.uniform(*cfg.mosaic_scale)
    c, s = math.cos(angle) * scale, math.sin(angle) * scale
    rotate = np.array([[c, -s, 0.0], [s, c, 0], [0, 0, 1]])
    shx = math.tan(math.radians(rng.uniform(-cfg.shear, cfg.shear)))
    shy = math.tan(math.radians(rng.uniform(-cfg.shear, cfg.shear)))
    shear = np.array([[1.0, shx, 0], [shy, 1, 0], [0, 0, 1]])
    tx = rng.uniform(0.5 - cfg.translate, 0.5 + cfg.translate) * tw
    ty = rng.uniform(0.5 - cfg.translate, 0.5 + cfg.translate) * th
    move = np.array([[1.0, 0, tx], [0, 1, ty], [0, 0, 1]])
    out: FloatArray = move @ shear @ rotate @ centre
    return out


def _warp_boxes(
    boxes: FloatArray, matrix: FloatArray, size: tuple[int, int]
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Transform xyxy boxes by their four corners; clip to ``size = (h, w)``; filter."""
    if len(boxes) == 0:
        return boxes.reshape(0, 4), np.zeros(0, dtype=bool)
    corners = boxes[:, [0, 1, 2, 1, 2, 3, 0, 3]].reshape(-1, 2)  # (4K, 2)
    pts = corners @ matrix[:2, :2].T + matrix[:2, 2]
    pts = pts.reshape(-1, 4, 2)
    warped = np.concatenate([pts.min(axis=1), pts.max(axis=1)], axis=1)
    area_before = (warped[:, 2] - warped[:, 0]) * (warped[:, 3] - warped[:, 1])
    h, w = size
    warped[:, 0::2] = warped[:, 0::2].clip(0, w)
    warped[:, 1::2] = warped[:, 1::2].clip(0, h)
    bw, bh = warped[:, 2] - warped[:, 0], warped[:, 3] - warped[:, 1]
    aspect = np.maximum(bw / np.maximum(bh, 1e-12), bh / np.maximum(bw, 1e-12))
    keep = (
        (bw > 0)
        & (bh > 0)
        & (bw * bh > MOSAIC_MIN_AREA_RATIO * np.maximum(area_before, 1e-12))
        & (aspect < MOSAIC_MAX_ASPECT)
    )
    return warped, keep


def mosaic(
    samples: Sequence[Sample],
    rng: np.random.Generator,
    input_size: tuple[int, int],
    config: AugmentConfig,
) -> Sample:
    """YOLOX ``MosaicDetection``: four images around a random centre, then a random affine.

    Parameters
    ----------
    samples : sequence of 4 Sample
        The images (the first is the requested one).
    rng : numpy.random.Generator
        Source of the centre and the affine parameters.
    input_size : (int, int)
        Network input ``(H, W)``; the mosaic canvas is ``(2H, 2W)`` and the result
        ``(H, W)``.
    config : AugmentConfig
        Affine ranges.

    Returns
    -------
    Sample
        An ``(H, W)`` image and its boxes (clipped; boxes that lost most of their area or
        became thinner than 1:20 dropped).
    """
    cv2 = _cv2()
    if len(samples) != 4:
        raise ValueError(f"mosaic needs 4 samples, got {len(samples)}")
    big_h, big_w = input_size
    canvas = np.full((2 * big_h, 2 * big_w, 3), int(PAD_VALUE), dtype=np.uint8)
    yc = int(rng.uniform(0.5 * big_h, 1.5 * big_h))
    xc = int(rng.uniform(0.5 * big_w, 1.5 * big_w))
    all_boxes, all_labels = [], []
    for k, sample in enumerate(samples):
        h0, w0 = sample.image.shape[:2]
        r = min(big_h / h0, big_w / w0)
        h, w = max(int(h0 * r), 1), max(int(w0 * r), 1)
        img = cv2.resize(sample.image, (w, h), interpolation=cv2.INTER_LINEAR)
        # quadrant k: top-left, top-right, bottom-left, bottom-right of the centre
        x1 = xc - w if k in (0, 2) else xc
        y1 = yc - h if k in (0, 1) else yc
        cx1, cy1 = max(x1, 0), max(y1, 0)
        cx2, cy2 = min(x1 + w, 2 * big_w), min(y1 + h, 2 * big_h)
        canvas[cy1:cy2, cx1:cx2] = img[cy1 - y1 : cy2 - y1, cx1 - x1 : cx2 - x1]
        b = sample.boxes * np.array([w / w0, h / h0, w / w0, h / h0]) + np.array([x1, y1, x1, y1])
        all_boxes.append(b)
        all_labels.append(sample.labels)
    boxes = np.concatenate(all_boxes) if all_boxes else np.zeros((0, 4))
    labels = np.concatenate(all_labels) if all_labels else np.zeros(0, dtype=np.int64)
    matrix = _affine_matrix(rng, (2 * big_h, 2 * big_w), (big_h, big_w), config)
    image = cv2.warpAffine(
        canvas, matrix[:2], dsize=(big_w, big_h), borderValue=(int(PAD_VALUE),) * 3
    )
    warped, keep = _warp_boxes(boxes, matrix, (big_h, big_w))
    return Sample(np.ascontiguousarray(image), warped[keep], labels[keep])


@dataclass
class TrainingSet(torch.utils.data.Dataset):  # type: ignore[type-arg]
    """Network inputs and targets from a dataset, with seeded augmentation.

    Items are addressed by ``(epoch, index)`` (what :class:`EpochBatchSampler` yields) and
    are ``(image Tensor[3, H, W] float32 BGR 0-255, targets Tensor[K, 5]
    [class, x1, y1, x2, y2] network-input pixels, index)``.

    Parameters
    ----------
    dataset : DetectionDataset
        The images.
    input_size : (int, int)
        Network input ``(H, W)``.
    augment : AugmentConfig
        Augmentation.
    seed : int
        Base seed.
    no_aug_from_epoch : int or None
        From this epoch on, no augmentation (YOLOX's last ``no_aug_epochs``).
    """

    dataset: DetectionDataset
    input_size: tuple[int, int]
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    seed: int = 0
    no_aug_from_epoch: int | None = None

    def __len__(self) -> int:
        """Number of images."""
        return len(self.dataset)

    def sample(self, epoch: int, index: int) -> Sample:
        """The augmented, letterboxed sample (boxes in input pixels); see the class doc."""
        rng = np.random.default_rng([self.seed, epoch, index])
        cfg = self.augment
        if self.no_aug_from_epoch is not None and epoch >= self.no_aug_from_epoch:
            cfg = AugmentConfig.none()
        if cfg.mosaic_prob > 0 and rng.uniform() < cfg.mosaic_prob:
            others = rng.integers(0, len(self.dataset), 3)
            sample = mosaic(
                [self.dataset.load(index), *(self.dataset.load(int(i)) for i in others)],
                rng,
                self.input_size,
                cfg,
            )
        else:
            sample = self.dataset.load(index)
        image, boxes = sample.image, sample.boxes
        if cfg.hsv_prob > 0 and rng.uniform() < cfg.hsv_prob:
            image = hsv_jitter(image, rng, cfg.hsv_gains)
        if cfg.flip_prob > 0 and rng.uniform() < cfg.flip_prob:
            image, boxes = flip_horizontal(image, boxes)
        return Sample(image, boxes, sample.labels)

    def __getitem__(self, key: tuple[int, int]) -> tuple[Tensor, Tensor, int]:
        """``(epoch, index)`` -> ``(image, targets, index)``."""
        epoch, index = key
        sample = self.sample(epoch, index)
        tensor, geometry = letterbox(sample.image, self.input_size)
        sx, sy = geometry.scale
        boxes = sample.boxes * np.array([sx, sy, sx, sy])
        side = np.minimum(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1])
        keep = side > self.augment.min_box_side
        targets = np.concatenate(
            [sample.labels[keep, None].astype(np.float64), boxes[keep]], axis=1
        ).reshape(-1, 5)
        return tensor, torch.from_numpy(targets).float(), int(index)


def collate(
    items: Sequence[tuple[Tensor, Tensor, int]],
) -> tuple[Tensor, list[Tensor], list[int]]:
    """Stack images; keep the per-image targets as a list."""
    return (
        torch.stack([im for im, _, _ in items]),
        [t for _, t, _ in items],
        [i for _, _, i in items],
    )


class EpochBatchSampler:
    """Seeded, process-aware batches of ``(epoch, index)`` keys (drop-last).

    Parameters
    ----------
    num_items : int
        Dataset length.
    batch_size : int
        Global batch (over all processes).
    seed : int
        Base seed; epoch ``e`` uses ``default_rng([seed, e]).permutation(num_items)``.
    rank, world_size : int
        This process and the process count; ``batch_size % world_size == 0``.
    shuffle : bool
        Permute (default) or keep the dataset order.
    """

    def __init__(
        self,
        num_items: int,
        batch_size: int,
        *,
        seed: int = 0,
        rank: int = 0,
        world_size: int = 1,
        shuffle: bool = True,
    ) -> None:
        if batch_size < 1 or batch_size % world_size:
            raise ConfigError(
                f"batch_size ({batch_size}) must be a positive multiple of the number of "
                f"processes ({world_size})"
            )
        if num_items < batch_size:
            raise ConfigError(
                f"the dataset has {num_items} images, fewer than one batch of {batch_size}"
            )
        if not 0 <= rank < world_size:
            raise ConfigError(f"rank {rank} out of range for {world_size} processes")
        self.num_items = num_items
        self.batch_size = batch_size
        self.seed = seed
        self.rank = rank
        self.world_size = world_size
        self.shuffle = shuffle
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Select the permutation of `epoch`."""
        self.epoch = epoch

    def __len__(self) -> int:
        """Batches per epoch."""
        return self.num_items // self.batch_size

    def __iter__(self) -> Iterator[list[tuple[int, int]]]:
        """Yield this process's share of each global batch."""
        order = (
            np.random.default_rng([self.seed, self.epoch]).permutation(self.num_items)
            if self.shuffle
            else np.arange(self.num_items)
        )
        local = self.batch_size // self.world_size
        for k in range(len(self)):
            chunk = order[k * self.batch_size : (k + 1) * self.batch_size]
            mine = chunk[self.rank * local : (self.rank + 1) * local]
            yield [(self.epoch, int(i)) for i in mine]
