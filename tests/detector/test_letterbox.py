from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.letterbox import (  # noqa: E402
    PAD_VALUE,
    LetterboxGeometry,
    letterbox,
    letterbox_batch,
    letterbox_geometry,
)

F64 = torch.float64


def test_geometry_of_the_pets_video() -> None:
    g = letterbox_geometry((576, 768), (416, 416))
    # r = min(416/576, 416/768) = 0.5417; 768 r = 416, 576 r = 312
    assert g.resized_size == (312, 416)
    assert g.scale == (416 / 768, 312 / 576)
    assert g.offset == (0, 0)


def test_non_integral_resize_uses_the_exact_per_axis_scale() -> None:
    g = letterbox_geometry((481, 640), (416, 416))
    # r = 0.65, 481 r = 312.65 -> 312 rows: sy = 312/481, not r
    assert g.resized_size == (312, 416)
    assert g.scale == (0.65, 312 / 481)


@pytest.mark.parametrize("offset", [(0, 0), (7, 3)])
def test_boxes_and_covariances_round_trip(offset: tuple[int, int]) -> None:
    rng = np.random.default_rng(11)
    g = LetterboxGeometry((481, 640), (416, 416), (312, 416), offset)
    xy = rng.uniform(0, 400, (20, 2))
    boxes = torch.tensor(np.concatenate([xy, xy + rng.uniform(1, 50, (20, 2))], 1), dtype=F64)
    a = torch.tensor(rng.normal(size=(20, 4, 4)), dtype=F64)
    covs = a @ a.transpose(1, 2)
    torch.testing.assert_close(g.boxes_to_input(g.boxes_to_original(boxes)), boxes)
    torch.testing.assert_close(g.boxes_to_original(g.boxes_to_input(boxes)), boxes)
    torch.testing.assert_close(g.covariances_to_input(g.covariances_to_original(covs)), covs)
    # D S D with D = diag(1/sx, 1/sy, 1/sx, 1/sy), the Jacobian of the inverse map
    sx, sy = g.scale
    d = torch.diag(torch.tensor([1 / sx, 1 / sy, 1 / sx, 1 / sy], dtype=F64))
    torch.testing.assert_close(g.covariances_to_original(covs), d @ covs @ d)
    # the full canvas region of the image maps to the full original image
    top, left = offset
    region = torch.tensor([[left, top, left + 416, top + 312]], dtype=F64)
    torch.testing.assert_close(
        g.boxes_to_original(region), torch.tensor([[0.0, 0.0, 640.0, 481.0]], dtype=F64)
    )


def test_letterbox_pads_top_left_with_114_and_keeps_bgr() -> None:
    rng = np.random.default_rng(5)
    image = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    tensor, g = letterbox(image, (64, 64))
    assert tensor.shape == (3, 64, 64) and tensor.dtype == torch.float32
    assert g.resized_size == (48, 64)
    assert (tensor[:, 48:, :] == PAD_VALUE).all()
    assert torch.equal(tensor, tensor.round())  # integer grey levels, as the uint8 official
    same, _ = letterbox(image, (60, 96))  # r = 1: no resampling, pasted as is
    assert torch.equal(same[:, :60, :80], torch.from_numpy(image).permute(2, 0, 1).float())
    rgb, _ = letterbox(image[:, :, ::-1].copy(), (60, 96), color_order="rgb")
    assert torch.equal(rgb, same)


def test_resize_matches_opencv_within_one_grey_level() -> None:
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(6)
    image = cv2.GaussianBlur(rng.integers(0, 256, (120, 160, 3), dtype=np.uint8), (5, 5), 2)
    tensor, g = letterbox(image, (64, 64))
    h, w = g.resized_size
    ref = cv2.resize(image, (w, h), interpolation=cv2.INTER_LINEAR).transpose(2, 0, 1)
    diff = np.abs(tensor[:, :h, :w].numpy() - ref.astype(np.float32))
    assert diff.max() <= 1.0


def test_batch_of_different_sizes() -> None:
    images = [np.zeros((100, 50, 3), np.uint8), np.zeros((30, 90, 3), np.uint8)]
    batch, geometries = letterbox_batch(images, (64, 64))
    assert batch.shape == (2, 3, 64, 64)
    assert [g.resized_size for g in geometries] == [(64, 32), (21, 64)]


def test_letterbox_errors() -> None:
    with pytest.raises(ValueError, match=r"\(H, W, 3\) array"):
        letterbox(np.zeros((10, 10), np.uint8), (32, 32))
    with pytest.raises(ValueError, match="must be uint8"):
        letterbox(np.zeros((10, 10, 3), np.float32), (32, 32))
    with pytest.raises(ValueError, match="color_order"):
        letterbox(np.zeros((10, 10, 3), np.uint8), (32, 32), color_order="hsv")
    with pytest.raises(ValueError, match="images is empty"):
        letterbox_batch([], (32, 32))
