"""Fixtures of the training tests: a tiny network and a synthetic dataset of bright boxes.

Everything here is small enough that a training step takes milliseconds on one CPU core:
a YOLOX of width 0.125 (8-channel stem, 32-channel head) on 64 x 64 inputs.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

TINY_SIZE = (64, 64)


def tiny_config(num_classes: int = 1):
    from probyolox.config import ModelConfig

    return ModelConfig(
        depth=0.33, width=0.125, depthwise=True, num_classes=num_classes, test_size=TINY_SIZE
    )


def tiny_model(seed: int = 0, num_classes: int = 1):
    from probyolox.models import build_model

    torch.manual_seed(seed)
    return build_model(tiny_config(num_classes))


def synthetic_dataset(n: int = 8, *, seed: int = 0, size=TINY_SIZE, boxes_per_image: int = 2):
    """Dark noise images with bright rectangles; the rectangles are the boxes (class 0)."""
    from probyolox.train import InMemoryDataset

    rng = np.random.default_rng(seed)
    h, w = size
    images, boxes, labels = [], [], []
    for _ in range(n):
        image = rng.integers(0, 50, (h, w, 3)).astype(np.uint8)
        bs = []
        for _ in range(boxes_per_image):
            bw, bh = rng.uniform(0.2, 0.45) * w, rng.uniform(0.2, 0.45) * h
            x1, y1 = rng.uniform(0, w - bw), rng.uniform(0, h - bh)
            x1, y1, bw, bh = int(x1), int(y1), int(bw), int(bh)
            image[y1 : y1 + bh, x1 : x1 + bw] = 220
            bs.append([x1, y1, x1 + bw, y1 + bh])
        images.append(image)
        boxes.append(bs)
        labels.append([0] * len(bs))
    return InMemoryDataset(images, boxes, labels, ["box"])


def batch_of(dataset, indices, *, epoch: int = 0, augment=None):
    """Letterboxed tensors and targets of `indices`, as the trainer builds them."""
    from probyolox.train import AugmentConfig, TrainingSet, collate

    ts = TrainingSet(dataset, TINY_SIZE, AugmentConfig.none() if augment is None else augment)
    return collate([ts[(epoch, i)] for i in indices])


@pytest.fixture
def tiny():
    """The helpers above, as a fixture (test modules cannot import this conftest)."""
    from types import SimpleNamespace

    return SimpleNamespace(
        SIZE=TINY_SIZE,
        config=tiny_config,
        model=tiny_model,
        dataset=synthetic_dataset,
        batch=batch_of,
    )
