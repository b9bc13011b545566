"""``utrack tune``: cross-validated settings written as a config file ``--config`` reads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from utrack_core.calibration import apply_model, load_model
from utrack_core.cli import main
from utrack_core.cli.demo import sample_dir
from utrack_core.eval import slice_mot_file
from utrack_core.io import read_seqinfo
from utrack_core.io.config_toml import config_from_toml
from utrack_core.tuning import calibrated_candidates

pytest.importorskip("trackeval")


@pytest.fixture(scope="module")
def two_sequences(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The bundled sample's two halves as sequences A and B, with learned covariances."""
    root = tmp_path_factory.mktemp("tune")
    src = sample_dir()
    info = read_seqinfo(src / "seqinfo.ini")
    model = load_model(src / "covariance_model.json")
    dets, gt = root / "dets", root / "gt"
    dets.mkdir()
    for name, split in (("A", "first_half"), ("B", "second_half")):
        raw = root / f"{name}.raw.txt"
        slice_mot_file(src / "det.txt", raw, num_frames=info.seq_length, split=split)
        apply_model(model, raw, dets / f"{name}.txt",
                    (float(info.im_width), float(info.im_height)))
        n = slice_mot_file(src / "gt" / "gt.txt", gt / name / "gt" / "gt.txt",
                           num_frames=info.seq_length, split=split)
        assert n > 0
        frames = {int(line.split(",")[0]) for line in raw.read_text().splitlines() if line}
        ini = (src / "seqinfo.ini").read_text().replace(
            f"seqLength={info.seq_length}", f"seqLength={max(frames)}"
        ).replace(f"name={info.name}", f"name={name}")
        (gt / name / "seqinfo.ini").write_text(ini)
    return dets, gt


def test_tune_writes_the_cross_validated_choice(two_sequences, tmp_path, capsys):
    dets, gt = two_sequences
    out = tmp_path / "tuned.toml"
    args = ["tune", "--tracker", "ut-ocsort", "--detections", str(dets), "--gt", str(gt),
            "--output", str(out), "--json", "--quiet", "--benchmark", "MOT17"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    labels = [c.label for c in calibrated_candidates("ocsort")]
    assert report["sequences"] == ["A", "B"]
    assert set(report["fold_choices"]) == {"A", "B"}
    assert report["chosen"] in labels and set(report["all_sequences"]) == set(labels)
    # the written file is the recommended candidate, whole, and names the tracker: the
    # best one where the cross-validation says tuning pays, else the defaults
    assert report["recommended"] == (report["chosen"] if report["tuning_pays"] else labels[0])
    assert report["written"] == report["recommended"]
    written = next(c for c in calibrated_candidates("ocsort") if c.label == report["written"])
    text = out.read_text()
    assert text.startswith(f"# utrack tune: {report['written']} (")
    assert 'tracker = "ut-ocsort"' in text
    assert config_from_toml(out) == written.config
    # --write best writes the best candidate whatever the cross-validation says
    best_out = tmp_path / "best.toml"
    assert main([*args[:-6], "--output", str(best_out), "--json", "--quiet", "--write", "best",
                 "--benchmark", "MOT17"]) == 0
    report_best = json.loads(capsys.readouterr().out)
    assert report_best["written"] == report_best["chosen"] == report["chosen"]
    best_cand = next(c for c in calibrated_candidates("ocsort") if c.label == report["chosen"])
    assert config_from_toml(best_out) == best_cand.config
    # the chosen label is the best on both sequences under the objective
    best = max(report["all_sequences"].values(), key=lambda s: s["HOTA"] + s["IDF1"])
    got = report["all_sequences"][report["chosen"]]
    assert got["HOTA"] + got["IDF1"] == pytest.approx(best["HOTA"] + best["IDF1"])
    # an existing output is refused without --overwrite, before any work
    assert main(args) != 0
    assert "exists; pass --overwrite" in capsys.readouterr().err


def test_tune_refuses_what_it_cannot_cross_validate(two_sequences, tmp_path, capsys):
    dets, gt = two_sequences
    one = tmp_path / "one"
    one.mkdir()
    (one / "A.txt").write_bytes((dets / "A.txt").read_bytes())
    base = ["tune", "--tracker", "ut-bytetrack", "--output", str(tmp_path / "t.toml")]
    assert main([*base, "--detections", str(one), "--gt", str(gt)]) == 2
    assert "at least two labelled sequences" in capsys.readouterr().err
    (one / "C.txt").write_bytes((dets / "B.txt").read_bytes())
    assert main([*base, "--detections", str(one), "--gt", str(gt)]) == 1
    assert "no <seq>/gt/gt.txt for C" in capsys.readouterr().err
    assert main([*base, "--detections", str(tmp_path / "nothing"), "--gt", str(gt)]) == 2
    assert "--detections" in capsys.readouterr().err


def test_the_written_file_says_why():
    from utrack_core.cli.tune import _reason
    from utrack_core.tuning import CrossValidation

    def cv(chosen, pays):
        return CrossValidation(chosen=chosen, fold_choices={}, tuned={}, default={},
                               all_sequences={}, default_label="default", tuning_pays=pays)

    assert _reason(cv("x", True), "recommended", "hota", 5) == (
        "best hota on 5 sequences; under cross-validation choosing beats the defaults")
    assert _reason(cv("x", False), "recommended", "hota", 5) == (
        "the best on all sequences (x) does not beat the calibrated preset under "
        "cross-validation")
    assert _reason(cv("default", False), "recommended", "hota", 5) == (
        "the calibrated preset itself scores the best hota on 5 sequences")  # no option named
    assert "--write best" in _reason(cv("x", False), "best", "hota", 5)
    assert "--write best" not in _reason(cv("default", False), "recommended", "hota", 5)
