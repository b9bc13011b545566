"""``utrack track --ray ADDRESS`` joining a two-node Ray cluster on this machine.

``ray.cluster_utils.Cluster`` starts a head and a second node (one CPU each) as separate
raylets; the command line connects by address, runs, and disconnects (it started the
connection, so it shuts it down). Two tasks are in flight and each node has one CPU, so
both nodes run tasks; the outputs must still equal the serial run byte for byte.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the Ray back-end needs: pip install 'utrack-core[ray]'")
from ray.cluster_utils import Cluster  # noqa: E402

from utrack_core.cli import main as utrack  # noqa: E402

from ..cli.test_cli import _synthetic  # noqa: E402


def test_track_on_a_two_node_cluster_equals_serial(tmp_path: Path) -> None:
    dets = tmp_path / "dets"
    dets.mkdir()
    for k in range(4):
        _synthetic(dets / f"seq{k}.txt", frames=40 + 7 * k)
    common = ["track", "--tracker", "ut-ocsort", "--detections", str(dets), "--quiet"]
    assert utrack([*common, "--output", str(tmp_path / "s")]) == 0
    if ray.is_initialized():  # a connection left by another module would be reused
        ray.shutdown()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        assert utrack([*common, "--output", str(tmp_path / "c"), "--ray", cluster.address]) == 0
        assert not ray.is_initialized()  # the command line closed the connection it opened
    finally:
        cluster.shutdown()
    names = sorted(p.name for p in (tmp_path / "s").glob("*.txt"))
    assert names == [f"seq{k}.txt" for k in range(4)]
    for name in names:
        assert (tmp_path / "c" / name).read_bytes() == (tmp_path / "s" / name).read_bytes()
