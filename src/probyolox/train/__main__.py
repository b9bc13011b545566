"""``python -m probyolox.train`` (e.g. ``torchrun --nproc_per_node 2 -m probyolox.train ...``)."""

from __future__ import annotations

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
