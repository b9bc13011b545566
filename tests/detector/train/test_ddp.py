"""DistributedDataParallel with 2 gloo processes on CPU == one process on the joined batch."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")
pytest.importorskip("cv2", reason="the training pipeline needs OpenCV")

import torch.distributed as dist  # noqa: E402

HERE = Path(__file__).resolve().parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.skipif(not dist.is_available(), reason="torch.distributed is not available")
def test_two_gloo_processes_average_to_the_joined_batch_gradient(
    tiny, tmp_path, monkeypatch
) -> None:
    monkeypatch.syspath_prepend(str(HERE))  # spawned children inherit sys.path
    sys.modules.pop("_ddp_worker", None)
    import _ddp_worker

    from probyolox.train import DistInfo

    torch.save(tiny.model(seed=3).state_dict(), tmp_path / "init.pt")
    torch.multiprocessing.spawn(
        _ddp_worker.run, args=(2, free_port(), str(tmp_path)), nprocs=2, join=True
    )
    torch.set_num_threads(1)
    single = _ddp_worker.build_trainer(tmp_path / "init.pt", tmp_path / "single", DistInfo())
    expected = _ddp_worker.gradients_and_step(single)
    ranks = [torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in range(2)]
    # the two processes took complementary halves of the same global batch
    assert torch.cat([r["indices"] for r in ranks]).tolist() == expected["indices"].tolist()
    # mean of the local losses = the joined-batch loss (normalised by all positives)
    joined_loss = (ranks[0]["loss"] + ranks[1]["loss"]) / 2
    torch.testing.assert_close(joined_loss, expected["loss"], rtol=1e-5, atol=1e-6)
    for name, grad in expected["grads"].items():
        for r in ranks:
            torch.testing.assert_close(r["grads"][name], grad, rtol=1e-4, atol=1e-6, msg=name)
    for name, weight in expected["weights"].items():
        torch.testing.assert_close(ranks[0]["weights"][name], weight, rtol=1e-5, atol=1e-7)
        assert torch.equal(ranks[0]["weights"][name], ranks[1]["weights"][name])
