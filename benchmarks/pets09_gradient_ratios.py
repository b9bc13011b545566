"""Why fine-tuning the whole converted YOLOX-nano diverges: per-layer gradient / weight norms.

    nice -n 10 .venv/bin/python benchmarks/pets09_gradient_ratios.py

One forward and backward pass of the Prob-YOLOX criterion (the settings of
``benchmarks/train_pets09.py``: person row of the COCO nano, input 320x416, M = 100 samples,
no augmentation) on 8 frames of the first half of PETS09-S2L1 (video positions 0, 10, ...,
70), at the initial weights. For every convolution weight it prints ``|grad| / |w|``, the
relative step a plain SGD update of learning rate 1 would take, and the medians per part
(CSPDarknet, PAFPN neck, head). The converted checkpoint has its batch norms folded into the
convolutions, so these ratios are what the learning rate acts on directly
(``docs/training.md``, "Fine-tuning more of the network").
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from train_pets09 import GT, ONNX, VIDEO  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--top", type=int, default=8, help="largest ratios to list")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)

    from probyolox.checkpoint import save_checkpoint
    from probyolox.onnx_convert import convert_onnx
    from probyolox.train import (
        AugmentConfig,
        LossConfig,
        MOTChallengeDataset,
        TrainConfig,
        Trainer,
        prepare_model,
    )
    from probyolox.train.data import collate

    with tempfile.TemporaryDirectory() as tmp:
        conv = convert_onnx(ONNX)
        coco = save_checkpoint(
            Path(tmp) / "coco.pth",
            conv.state_dict,
            model_config=conv.model_config,
            class_names=conv.class_names,
            metadata=conv.metadata,
        )
        model, model_config, names, _ = prepare_model(coco, classes=["person"])
        dataset = MOTChallengeDataset(VIDEO, GT, frames=(0, 80), classes=(1,))
        config = TrainConfig(epochs=1, batch_size=8, warmup_epochs=0, no_aug_epochs=0,
                             trainable="all", input_size=(320, 416), ema=False)  # fmt: skip
        trainer = Trainer(model, model_config, dataset, Path(tmp) / "run", config=config,
                          loss=LossConfig(num_samples=100), augment=AugmentConfig.none(),
                          class_names=names)  # fmt: skip
        images, targets, indices = collate([trainer.training_set[(0, i)] for i in range(0, 80, 10)])
        trainer.compute_loss(images, targets, indices, 0).total.backward()

    rows = []
    for name, param in model.named_parameters():
        if param.grad is None or param.ndim < 2 or float(param.detach().norm()) == 0:
            continue  # biases, and the log-variance branch (zero-initialised weights)
        w, g = float(param.detach().norm()), float(param.grad.norm())
        rows.append((g / w, name, w, g))
    rows.sort(reverse=True)
    print(f"{'|grad|/|w|':>11}  {'parameter':<52} {'|w|':>8} {'|grad|':>9}")
    for ratio, name, w, g in rows[: args.top]:
        print(f"{ratio:11.4f}  {name:<52} {w:8.3g} {g:9.3g}")
    parts = {
        "CSPDarknet stem": lambda n: n.startswith("backbone.backbone.stem."),
        "CSPDarknet without the stem": lambda n: n.startswith("backbone.backbone.")
        and not n.startswith("backbone.backbone.stem."),
        "PAFPN neck": lambda n: n.startswith("backbone.") and not n.startswith("backbone.backbone."),
        "head (without the log-variance branch)": lambda n: n.startswith("head."),
    }
    for label, member in parts.items():
        ratios = [r for r, n, _, _ in rows if member(n)]
        print(f"median |grad|/|w|, {label:<40} {statistics.median(ratios):9.4f} ({len(ratios)} tensors)")
    total = torch.sqrt(sum((p.grad**2).sum() for n, p in model.named_parameters()
                           if p.grad is not None and not n.startswith("backbone.backbone.stem.")))  # fmt: skip
    print(f"total gradient norm without the stem: {float(total):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
