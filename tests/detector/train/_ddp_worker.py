"""Worker of test_ddp.py, importable by spawned processes (not a test module).

Each process joins a gloo group on 127.0.0.1, builds the same tiny model and data, takes
its share of the first global batch from the trainer's own sampler, and saves the
DDP-averaged gradients and the weights after one optimiser step.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import torch
import torch.distributed as dist


def _helpers():
    """This folder's conftest.py, loaded by path (its module name is pytest's business)."""
    path = Path(__file__).with_name("conftest.py")
    spec = importlib.util.spec_from_file_location("_probyolox_train_test_helpers", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build_trainer(state_path: Path, output: Path, dist_info):
    from probyolox.train import AugmentConfig, LossConfig, TrainConfig, Trainer

    helpers = _helpers()
    model = helpers.tiny_model()
    model.load_state_dict(torch.load(state_path, weights_only=True))
    config = TrainConfig(
        epochs=1, batch_size=4, warmup_epochs=0.0, no_aug_epochs=0, input_size=(64, 64),
        basic_lr_per_img=0.01 / 4, trainable="all", freeze_bn=True, seed=7,
    )  # fmt: skip
    return Trainer(
        model,
        helpers.tiny_config(),
        helpers.synthetic_dataset(8, seed=1),
        output,
        config=config,
        loss=LossConfig(num_samples=16),
        augment=AugmentConfig(flip_prob=0.5, hsv_prob=1.0),
        dist_info=dist_info,
    )


def first_batch(trainer):
    from probyolox.train import collate

    keys = next(iter(trainer.sampler))
    return collate([trainer.training_set[k] for k in keys])


def gradients_and_step(trainer) -> dict:
    images, targets, indices = first_batch(trainer)
    result = trainer.compute_loss(images, targets, indices, iteration=0)
    result.total.backward()
    grads = {n: p.grad.detach().clone() for n, p in trainer.model.named_parameters()}
    trainer.optimizer.zero_grad(set_to_none=True)
    trainer.train_step(images, targets, indices)
    weights = {n: p.detach().clone() for n, p in trainer.model.named_parameters()}
    return {
        "grads": grads,
        "weights": weights,
        "loss": result.total.detach(),
        "indices": torch.tensor(indices),
    }


def run(rank: int, world: int, port: int, folder: str) -> None:
    from probyolox.train import DistInfo

    torch.set_num_threads(1)
    dist.init_process_group(
        "gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=world
    )
    try:
        root = Path(folder)
        trainer = build_trainer(
            root / "init.pt", root / f"run{rank}", DistInfo(rank, world, rank, "gloo")
        )
        torch.save(gradients_and_step(trainer), root / f"rank{rank}.pt")
    finally:
        dist.destroy_process_group()
