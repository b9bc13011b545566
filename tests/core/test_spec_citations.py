"""Every "SPEC section N" citation in the code names a section of docs/spec.md (issue #28)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "docs" / "spec.md"
# "SPEC section 5", "SPEC sections 2-7", "SPEC 3-4", "SPEC 2, 5", "(SPEC 8)"
CITATION = re.compile(r"\bSPEC(?: sections?)? (\d+(?:\s*[-,]\s*\d+)*)")


def _sections() -> set[int]:
    return {int(m) for m in re.findall(r"^## (\d+)\. ", SPEC.read_text(), flags=re.MULTILINE)}


def _cited(text: str) -> set[int]:
    numbers: set[int] = set()
    for group in CITATION.findall(text):
        for part in re.split(r"\s*,\s*", group):
            low, _, high = part.partition("-")
            numbers.update(range(int(low), int(high or low) + 1))
    return numbers


def test_the_specification_has_its_numbered_sections() -> None:
    assert _sections() == set(range(1, 10))


def test_every_citation_in_the_code_resolves() -> None:
    sections = _sections()
    cited: dict[str, set[int]] = {}
    for path in sorted((ROOT / "src").rglob("*.py")):
        numbers = _cited(path.read_text(encoding="utf-8"))
        if numbers:
            cited[str(path.relative_to(ROOT))] = numbers
    assert len(cited) >= 10, cited  # the code does cite it
    dangling = {name: sorted(n - sections) for name, n in cited.items() if n - sections}
    assert dangling == {}


def test_citation_parser() -> None:
    assert _cited("see SPEC section 5 and SPEC sections 2-4; SPEC 8, 9") == {2, 3, 4, 5, 8, 9}
    assert _cited("SPECT_VARIANCE = 0.1") == set()
