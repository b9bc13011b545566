from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.partial import PartialFile, PartialMismatchError
from utrack_core import Detections


def _dets(seed: int, n: int) -> Detections:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 500, (n, 2))
    a = rng.normal(size=(n, 4, 4))
    return Detections(
        boxes=np.concatenate([xy, xy + rng.uniform(1, 80, (n, 2))], 1),
        scores=rng.uniform(0, 1, n),
        labels=rng.integers(0, 80, n),
        covariances=a @ a.transpose(0, 2, 1) + np.eye(4),
    )


def _same(a: Detections, b: Detections) -> bool:
    return a.equals(b)


def test_round_trip_is_bit_exact(tmp_path: Path) -> None:
    items = [(1, _dets(1, 3)), (2, _dets(2, 0)), (3, _dets(3, 5))]
    store = PartialFile(tmp_path / "o.partial", {"run": 1})
    store.append(items[:2])
    store.append(items[2:])
    got = list(store.records())
    assert [f for f, _ in got] == [1, 2, 3]
    assert all(_same(a, b) for (_, a), (_, b) in zip(got, items, strict=True))
    again = PartialFile(tmp_path / "o.partial", {"run": 1})
    assert again.frames == (1, 2, 3)


def test_torn_tail_and_corrupt_record_are_dropped(tmp_path: Path) -> None:
    path = tmp_path / "o.partial"
    store = PartialFile(path, {"run": 1})
    store.append([(1, _dets(1, 2)), (2, _dets(2, 2))])
    size = path.stat().st_size
    with path.open("r+b") as fh:  # flip a byte in the last record's payload
        fh.seek(size - 3)
        byte = fh.read(1)
        fh.seek(size - 3)
        fh.write(bytes([byte[0] ^ 0xFF]))
    with path.open("ab") as fh:
        fh.write(b"FR\x00")
    reopened = PartialFile(path, {"run": 1})
    assert reopened.frames == (1,)
    assert path.stat().st_size < size


def test_truncate_to_batch_boundary(tmp_path: Path) -> None:
    store = PartialFile(tmp_path / "o.partial", {"run": 1})
    store.append([(i, _dets(i, i)) for i in range(1, 6)])
    store.truncate_to(4)
    assert store.frames == (1, 2, 3, 4)
    store.append([(5, _dets(50, 1))])
    assert [f for f, _ in store.records()] == [1, 2, 3, 4, 5]
    assert PartialFile(tmp_path / "o.partial", {"run": 1}).frames == (1, 2, 3, 4, 5)


def test_other_settings_are_refused_or_restarted(tmp_path: Path) -> None:
    path = tmp_path / "o.partial"
    PartialFile(path, {"a": 1, "b": [1, 2]}).append([(1, _dets(1, 1))])
    with pytest.raises(PartialMismatchError, match=r"differs in: b\).*--restart"):
        PartialFile(path, {"a": 1, "b": [1, 3]})
    fresh = PartialFile(path, {"a": 1, "b": [1, 3]}, restart=True)
    assert fresh.frames == ()
    path.write_bytes(b"something else")
    with pytest.raises(PartialMismatchError, match="not a probyolox partial file"):
        PartialFile(path, {"a": 1})
