"""Checkpoints shipped inside the package, usable by name.

``probyolox detect --checkpoint pets09-person ...`` and
``Detector.from_checkpoint("pets09-person")`` resolve a bundled name through
:func:`bundled_checkpoint_path`, which checks the file against the sha256 of its card
(``<name>.json`` next to it: training command, data, metrics, licence).

==================  =======================================================================
name                what
==================  =======================================================================
``pets09-person``   YOLOX-nano Prob-YOLOX, one class (person), fine-tuned from the COCO
                    YOLOX-nano on the first half of PETS09-S2L1 (``benchmarks/
                    train_pets09.py``). Research / non-commercial use (PETS 2009 footage,
                    MOT15 ground truth CC BY-NC-SA 3.0); see ``pets09-person.json``.
==================  =======================================================================
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from ..errors import CheckpointError

__all__ = ["BUNDLED_CHECKPOINTS", "bundled_card", "bundled_checkpoint_path"]

_HERE = Path(__file__).resolve().parent
#: Bundled checkpoint names and their cards (JSON next to this file).
BUNDLED_CHECKPOINTS: dict[str, str] = {"pets09-person": "pets09-person.json"}


def bundled_card(name: str) -> dict[str, Any]:
    """Return the card of a bundled checkpoint (``file``, ``sha256``, command, metrics, licence)."""
    if name not in BUNDLED_CHECKPOINTS:
        raise CheckpointError(
            f"{name!r} is not a bundled checkpoint (bundled: {', '.join(BUNDLED_CHECKPOINTS)})"
        )
    path = _HERE / BUNDLED_CHECKPOINTS[name]
    try:
        card: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CheckpointError(
            f"the card of bundled checkpoint {name!r} is unreadable: {exc}"
        ) from None
    return card


def bundled_checkpoint_path(name: str) -> Path | None:
    """Path of the bundled checkpoint `name`, verified against its sha256; None if unknown.

    Raises
    ------
    CheckpointError
        If `name` is bundled but its file is missing or does not match the card's sha256
        (a broken installation or a Git LFS pointer instead of the file).
    """
    if name not in BUNDLED_CHECKPOINTS:
        return None
    card = bundled_card(name)
    path = _HERE / str(card["file"])
    if not path.is_file():
        raise CheckpointError(f"bundled checkpoint {name!r}: {path} is missing from the package")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()  # 2 MB: a few milliseconds
    if digest != card["sha256"]:
        raise CheckpointError(
            f"bundled checkpoint {name!r}: {path} has sha256 {digest}, its card says "
            f"{card['sha256']}; reinstall the package"
        )
    return path
