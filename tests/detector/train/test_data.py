"""Datasets, augmentation and the batch sampler."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")
cv2 = pytest.importorskip("cv2", reason="augmentation and image reading need OpenCV")

from probyolox.errors import ConfigError  # noqa: E402
from probyolox.train import (  # noqa: E402
    AugmentConfig,
    COCODataset,
    EpochBatchSampler,
    InMemoryDataset,
    MOTChallengeDataset,
    TrainingSet,
)
from probyolox.train.data import flip_horizontal, hsv_jitter, mosaic  # noqa: E402


def brightness_inside(image: torch.Tensor, box) -> float:
    x1, y1, x2, y2 = (round(float(v)) for v in box)
    return float(image[:, y1:y2, x1:x2].mean())


def test_sampler_splits_global_batches_across_processes() -> None:
    single = list(EpochBatchSampler(10, 4, seed=3))
    ranks = [list(EpochBatchSampler(10, 4, seed=3, rank=r, world_size=2)) for r in range(2)]
    assert len(single) == 2  # drop-last: 10 // 4
    for k, batch in enumerate(single):
        assert ranks[0][k] + ranks[1][k] == batch
    sampler = EpochBatchSampler(10, 4, seed=3)
    sampler.set_epoch(1)
    other = list(sampler)
    assert other != single and all(e == 1 for b in other for e, _ in b)
    assert list(EpochBatchSampler(10, 4, seed=3)) == single  # deterministic
    with pytest.raises(ConfigError, match="positive multiple of the number of processes"):
        EpochBatchSampler(10, 3, world_size=2)
    with pytest.raises(ConfigError, match="fewer than one batch"):
        EpochBatchSampler(3, 4)


def test_training_items_depend_only_on_seed_epoch_index(tiny) -> None:
    ds = tiny.dataset(4)
    ts = TrainingSet(ds, tiny.SIZE, AugmentConfig(), seed=5)
    a, b = ts[(2, 1)], ts[(2, 1)]
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1]) and a[2] == 1
    c = ts[(3, 1)]
    assert not torch.equal(a[0], c[0]) or not torch.equal(a[1], c[1])


def test_flip_and_letterbox_keep_boxes_on_their_pixels(tiny) -> None:
    ds = tiny.dataset(3, size=(48, 96))
    ts = TrainingSet(ds, (64, 64), AugmentConfig(hsv_prob=0.0, flip_prob=1.0), seed=0)
    for i in range(3):
        image, targets, _ = ts[(0, i)]
        assert image.shape == (3, 64, 64)
        assert targets.shape == (2, 5) and (targets[:, 0] == 0).all()
        for box in targets[:, 1:]:
            assert brightness_inside(image, box) > 180  # the rectangles are 220, noise < 50
        sx = 64 / 96
        orig = ds.load(i).boxes
        expected_x1 = (96 - orig[:, 2]) * sx
        np.testing.assert_allclose(sorted(targets[:, 1].numpy()), sorted(expected_x1), atol=1e-4)


def test_flip_horizontal_golden() -> None:
    image = np.zeros((2, 10, 3), dtype=np.uint8)
    image[:, 0] = 255
    flipped, boxes = flip_horizontal(image, np.array([[0.0, 0.0, 1.0, 2.0]]))
    assert flipped[0, 9, 0] == 255 and boxes.tolist() == [[9.0, 0.0, 10.0, 2.0]]


def test_hsv_jitter() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (8, 8, 3)).astype(np.uint8)
    same = hsv_jitter(image, np.random.default_rng(1), (0, 0, 0))
    assert np.abs(same.astype(int) - image.astype(int)).max() <= 3  # HSV round trip
    moved = [hsv_jitter(image, np.random.default_rng(s), (5, 30, 30)) for s in range(5)]
    assert any(np.abs(m.astype(int) - image.astype(int)).max() > 3 for m in moved)
    assert all(m.shape == image.shape and m.dtype == np.uint8 for m in moved)


def test_mosaic_boxes_cover_their_rectangles(tiny) -> None:
    ds = tiny.dataset(4)
    cfg = AugmentConfig(degrees=0.0, shear=0.0, translate=0.1, mosaic_scale=(0.5, 1.5))
    found = 0
    for seed in range(6):
        sample = mosaic([ds.load(i) for i in range(4)], np.random.default_rng(seed), (64, 64), cfg)
        assert sample.image.shape == (64, 64, 3)
        assert ((sample.boxes >= 0) & (sample.boxes <= 64)).all()
        for box in sample.boxes:
            x1, y1, x2, y2 = (round(v) for v in box)
            if x2 - x1 >= 3 and y2 - y1 >= 3:
                found += 1
                assert sample.image[y1 + 1 : y2 - 1, x1 + 1 : x2 - 1].mean() > 150
    assert found > 0
    ts = TrainingSet(ds, tiny.SIZE, AugmentConfig(mosaic_prob=1.0), seed=0, no_aug_from_epoch=1)
    assert ts[(0, 0)][0].shape == (3, 64, 64)
    plain = TrainingSet(ds, tiny.SIZE, AugmentConfig.none())
    assert torch.equal(ts[(1, 2)][0], plain[(0, 2)][0])  # no augmentation from epoch 1


def write_images(folder, n, size=(40, 60)):
    folder.mkdir(parents=True)
    for i in range(n):
        image = np.full((*size, 3), 10 * i, dtype=np.uint8)
        cv2.imwrite(str(folder / f"{i + 1:06d}.png"), image)


def test_mot_dataset_selects_classes_visibility_and_frames(tmp_path) -> None:
    write_images(tmp_path / "img1", 3)
    gt = tmp_path / "gt.txt"
    gt.write_text(
        "1,1,5,5,10,20,1,1,1.0\n"  # pedestrian
        "1,2,20,5,10,20,1,7,1.0\n"  # static person: not class 1
        "2,1,6,5,10,20,1,1,0.1\n"  # barely visible
        "2,3,30,5,10,20,0,1,1.0\n"  # conf 0: ignored
        "3,1,50,30,20,20,1,1,1.0\n"  # sticks out of the 60 x 40 image: clipped
    )
    ds = MOTChallengeDataset(tmp_path / "img1", gt, min_visibility=0.25)
    assert len(ds) == 3 and ds.class_names == ("person",)
    assert ds.load(0).boxes.tolist() == [[5.0, 5.0, 15.0, 25.0]]
    assert len(ds.load(1).boxes) == 0
    assert ds.load(2).boxes.tolist() == [[50.0, 30.0, 60.0, 40.0]]
    both = MOTChallengeDataset(tmp_path / "img1", gt, classes=[1, 7], include_ignored=True,
                               class_names=["pedestrian", "static"], frames=(0, 2))  # fmt: skip
    assert len(both) == 2 and both.load(0).labels.tolist() == [0, 1]
    assert len(both.load(1).boxes) == 2
    mot15 = tmp_path / "gt15.txt"
    mot15.write_text("2,4,1,1,5,5,1,-1,-1,-1\n")  # MOT15: no class column
    assert MOTChallengeDataset(tmp_path / "img1", mot15).load(1).labels.tolist() == [0]


def test_mot_dataset_from_a_video(tmp_path) -> None:
    path = tmp_path / "v.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5, (32, 24))
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG")
    for i in range(4):
        writer.write(np.full((24, 32, 3), 40 * i, dtype=np.uint8))
    writer.release()
    gt = tmp_path / "gt.txt"
    gt.write_text("2,1,1,1,5,5,1,1,1\n3,1,2,2,5,5,1,1,1\n")
    ds = MOTChallengeDataset(path, gt, frames=(1, 3))
    assert len(ds) == 2 and ds.load(0).boxes.tolist() == [[1.0, 1.0, 6.0, 6.0]]
    assert abs(int(ds.load(1).image.mean()) - 80) < 8


def test_coco_dataset(tmp_path) -> None:
    write_images(tmp_path / "images", 2)
    data = {
        "images": [{"id": 7, "file_name": "000002.png"}, {"id": 3, "file_name": "000001.png"}],
        "annotations": [
            {"image_id": 3, "bbox": [1, 2, 10, 10], "category_id": 1, "iscrowd": 0},
            {"image_id": 3, "bbox": [5, 5, 4, 4], "category_id": 2, "iscrowd": 0},
            {"image_id": 7, "bbox": [0, 0, 20, 20], "category_id": 1, "iscrowd": 1},
        ],
        "categories": [{"id": 2, "name": "car"}, {"id": 1, "name": "pedestrian"}],
    }
    path = tmp_path / "ann.json"
    path.write_text(json.dumps(data))
    ds = COCODataset(path, tmp_path / "images")
    assert ds.class_names == ("pedestrian", "car") and len(ds) == 2
    first = ds.load(0)  # image id 3
    assert first.boxes.tolist() == [[1.0, 2.0, 11.0, 12.0], [5.0, 5.0, 9.0, 9.0]]
    assert first.labels.tolist() == [0, 1]
    assert len(ds.load(1).boxes) == 0  # crowd skipped
    people = COCODataset(path, tmp_path / "images", categories=["pedestrian"], include_crowd=True)
    assert people.class_names == ("pedestrian",) and len(people.load(1).boxes) == 1
    with pytest.raises(ConfigError, match="unknown COCO category 'bus'"):
        COCODataset(path, tmp_path / "images", categories=["bus"])


def test_in_memory_dataset_errors() -> None:
    image = np.zeros((8, 8, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="got 1 images, 2 box arrays"):
        InMemoryDataset([image], [[], []], [[]], ["a"])
    with pytest.raises(ValueError, match="labels outside"):
        InMemoryDataset([image], [[[0, 0, 4, 4]]], [[1]], ["a"])
