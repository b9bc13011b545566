"""The worked examples of ``docs/`` run: the numbers on those pages are the library's output."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
PAGES = ["conventions.md", "input_policy.md"]
_BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


@pytest.mark.parametrize("page", PAGES)
def test_doc_examples_run(page: str) -> None:
    path = DOCS / page
    if not path.exists():
        pytest.skip(f"{path} is not part of this checkout")
    text = path.read_text(encoding="utf-8")
    blocks = [b for b in _BLOCK.findall(text) if ">>>" in b]
    if page == "conventions.md":
        assert len(blocks) >= 8  # the worked example is really collected
    test = doctest.DocTestParser().get_doctest("\n".join(blocks), {}, page, str(path), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    out: list[str] = []
    runner.run(test, out=out.append)
    assert runner.failures == 0, "".join(out)
