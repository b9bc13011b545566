"""``probyolox train`` and ``python -m probyolox.train``: a few steps on tiny inputs."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")
cv2 = pytest.importorskip("cv2", reason="the training pipeline needs OpenCV")

from probyolox.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from probyolox.cli import main as probyolox_main  # noqa: E402
from probyolox.train.cli import main as train_main  # noqa: E402


@pytest.fixture
def mot_folder(tmp_path, tiny):
    ds = tiny.dataset(4)
    images = tmp_path / "img1"
    images.mkdir()
    rows = []
    for i in range(len(ds)):
        sample = ds.load(i)
        cv2.imwrite(str(images / f"{i + 1:06d}.png"), sample.image)
        for k, (x1, y1, x2, y2) in enumerate(sample.boxes):
            rows.append(f"{i + 1},{k + 1},{x1},{y1},{x2 - x1},{y2 - y1},1,1,1.0")
    gt = tmp_path / "gt.txt"
    gt.write_text("\n".join(rows) + "\n")
    init = save_checkpoint(tmp_path / "init.pt", tiny.model().state_dict(),
                           model_config=tiny.config(), class_names=["person"])  # fmt: skip
    return images, gt, init


def common(images, gt, init, out):
    return [
        "--init", str(init), "--mot-source", str(images), "--mot-gt", str(gt),
        "--output", str(out), "--no-progress", "--threads", "1",
        "--set", "epochs=2", "--set", "batch_size=2", "--set", "input_size=[64, 64]",
        "--set", "warmup_epochs=0", "--set", "no_aug_epochs=1", "--set", "loss.num_samples=8",
        "--set", "augment.flip_prob=0.5",
    ]  # fmt: skip


def test_probyolox_train_writes_a_usable_checkpoint(mot_folder, tmp_path, capsys) -> None:
    images, gt, init = mot_folder
    out = tmp_path / "run"
    assert probyolox_main(["train", *common(images, gt, init, out), "--max-iterations", "2"]) == 0
    assert "wrote" in capsys.readouterr().out
    ckpt = load_checkpoint(out / "model.pt")
    assert ckpt.class_names == ("person",)
    meta = ckpt.metadata
    assert meta["data"]["format"] == "motchallenge" and meta["data"]["images"] == 4
    assert meta["train"]["loss"]["num_samples"] == 8 and meta["train"]["iteration"] == 2
    assert meta["command"].startswith("probyolox train")
    # resume finishes the second epoch
    assert train_main([*common(images, gt, init, out), "--resume"]) == 0
    assert load_checkpoint(out / "last.pt").metadata["train_state"]["iteration"] == 4

    from probyolox import Detector

    dets = Detector.from_checkpoint(out / "model.pt", device="cpu").detect(
        np.zeros((64, 64, 3), dtype=np.uint8)
    )
    assert len(dets) == 1


def test_train_cli_config_file_and_errors(mot_folder, tmp_path, capsys) -> None:
    images, gt, init = mot_folder
    cfg = tmp_path / "train.toml"
    cfg.write_text("[train]\nepochs = 1\nbatch_size = 4\n[loss]\nregression = 'nll'\n")
    args = [
        "--init", str(init), "--mot-source", str(images), "--mot-gt", str(gt),
        "--output", str(tmp_path / "r"), "--no-progress", "--set", "input_size=[64,64]",
        "--set", "warmup_epochs=0", "--set", "no_aug_epochs=0", "--config", str(cfg),
    ]  # fmt: skip
    assert train_main(args) == 0
    assert (
        load_checkpoint(tmp_path / "r" / "model.pt").metadata["train"]["loss"]["regression"]
        == "nll"
    )
    capsys.readouterr()
    assert train_main([*args, "--set", "loss.bogus=1"]) == 1
    assert "unknown LossConfig keys: ['bogus']" in capsys.readouterr().err
    assert train_main([*args, "--set", "model.depth=1"]) == 1
    assert "unknown section 'model'" in capsys.readouterr().err
    assert train_main(["--output", str(tmp_path / "x"), "--init", str(init)]) == 1
    assert "give training data" in capsys.readouterr().err
