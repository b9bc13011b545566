"""A crafted checkpoint whose unpickling would run code is rejected, and the code never runs."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from probyolox import CheckpointError, load_checkpoint  # noqa: E402


class _RunsCode:
    """Unpickling this calls ``Path.touch(marker)``: what a malicious checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


@pytest.mark.parametrize("zipfile", [True, False])
def test_code_in_a_checkpoint_is_never_executed(tmp_path: Path, zipfile: bool) -> None:
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pth"
    torch.save(
        {"model": {"x": torch.zeros(1)}, "payload": _RunsCode(marker)},
        path,
        _use_new_zipfile_serialization=zipfile,
    )
    with pytest.raises(CheckpointError, match="weights_only"):
        load_checkpoint(path)
    assert not marker.exists()


def test_a_raw_pickle_file_is_rejected_without_running_it(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps(_RunsCode(marker)))
    with pytest.raises(CheckpointError):
        load_checkpoint(path)
    assert not marker.exists()
    # the payload is real: unpickling it outside our loader does create the marker
    pickle.loads(path.read_bytes())
    assert marker.exists()
    os.remove(marker)
