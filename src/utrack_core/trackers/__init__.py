"""Trackers: ByteTrack and OC-SORT, each with the UncertaintyTrack extensions."""

from __future__ import annotations

from .bytetrack import ByteTrack
from .ocsort import OCSORT

__all__ = ["OCSORT", "ByteTrack"]
