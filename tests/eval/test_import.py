"""Importing the evaluation package must stay NumPy-only (trackeval/SciPy load lazily)."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _modules_after(statement: str) -> set[str]:
    code = f"import sys; {statement}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return set(out.stdout.split())


def test_eval_import_is_numpy_only() -> None:
    mods = _modules_after("import utrack_core.eval")
    bad = {"trackeval", "scipy", "torch", "cv2", "lap", "matplotlib"} & {
        m.split(".")[0] for m in mods
    }
    assert not bad, bad


def test_core_does_not_import_eval() -> None:
    mods = _modules_after("import utrack_core")
    assert "utrack_core.eval" not in mods


def test_public_names_exist() -> None:
    import utrack_core.eval as ev

    for name in ev.__all__:
        assert hasattr(ev, name), name


def test_missing_trackeval_says_what_to_install(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    from utrack_core.eval import evaluate_mot_challenge

    seq = tmp_path / "gt" / "SEQ-01"
    (seq / "gt").mkdir(parents=True)
    (seq / "gt" / "gt.txt").write_text("1,1,0,0,10,10,1,1,1\n")
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=SEQ-01\nseqLength=1\n")
    res = tmp_path / "res"
    res.mkdir()
    (res / "SEQ-01.txt").write_text("")
    monkeypatch.setitem(sys.modules, "trackeval", None)  # makes `import trackeval` fail
    with pytest.raises(ImportError, match=r"pip install 'utrack-core\[eval\]'"):
        evaluate_mot_challenge(tmp_path / "gt", res)
