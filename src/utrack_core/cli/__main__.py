"""``python -m utrack_core.cli``."""

from __future__ import annotations

from . import main

raise SystemExit(main())
