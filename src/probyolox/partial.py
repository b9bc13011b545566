"""The ``.partial`` file that makes ``probyolox detect`` resumable.

Detections of completed frames are appended to ``OUTPUT.partial`` as binary records
(exact float64 bytes, each with a CRC-32), after a header that records the run's settings
(its *fingerprint*). An interrupted run leaves this file behind; the next run with the same
settings reads it, drops a torn or unfinished tail, and continues after the last complete
batch. The final detection file is always written from these records, so an interrupted and
resumed run produces the same bytes as an uninterrupted one.

Layout: ``MAGIC`` line, one JSON line (the fingerprint), then records
``b"FR" | <q frame> <q n> <I crc32> | boxes n*4 f8 | scores n f8 | labels n i8 | covs n*16 f8``
(little-endian; the CRC covers the payload).
"""

from __future__ import annotations

import json
import logging
import os
import struct
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from utrack_core import Detections

from .errors import ProbYOLOXError

__all__ = ["PartialFile", "PartialMismatchError"]

logger = logging.getLogger(__name__)

MAGIC = b"PROBYOLOX-PARTIAL 1\n"
_RECORD_TAG = b"FR"
_HEADER = struct.Struct("<qqI")
_WORDS_PER_ROW = 4 + 1 + 1 + 16  # boxes, score, label, covariance (8 bytes each)


class PartialMismatchError(ProbYOLOXError):
    """The ``.partial`` file was written by a run with other settings."""


def _payload(dets: Detections) -> bytes:
    n = len(dets)
    covs = dets.covariances if dets.covariances is not None else np.zeros((n, 4, 4))
    return b"".join(
        [
            np.ascontiguousarray(dets.boxes, dtype="<f8").tobytes(),
            np.ascontiguousarray(dets.scores, dtype="<f8").tobytes(),
            np.ascontiguousarray(dets.labels, dtype="<i8").tobytes(),
            np.ascontiguousarray(covs, dtype="<f8").tobytes(),
        ]
    )


def _decode(n: int, payload: bytes) -> Detections:
    offset = 0

    def take(dtype: str, count: int) -> np.ndarray:
        nonlocal offset
        arr = np.frombuffer(payload, dtype=dtype, count=count, offset=offset)
        offset += arr.nbytes
        return arr

    boxes = take("<f8", 4 * n).reshape(n, 4)
    scores = take("<f8", n)
    labels = take("<i8", n)
    covs = take("<f8", 16 * n).reshape(n, 4, 4)
    # The payload passed its CRC-32 and was written from a Detections by _encode, so its
    # arrays satisfy every rule of the constructor (tests/detector/test_partial.py).
    return Detections.trusted(
        boxes.astype(np.float64),
        scores.astype(np.float64),
        labels.astype(np.int64),
        covs.astype(np.float64),
    )


class PartialFile:
    """Append-only store of completed frames, tied to one run's fingerprint.

    Parameters
    ----------
    path : Path
        The ``.partial`` file.
    fingerprint : mapping
        JSON-serialisable settings of the run; a file with another fingerprint is refused.
    restart : bool
        Discard an existing file instead of resuming from it.
    """

    def __init__(
        self, path: str | os.PathLike[str], fingerprint: Mapping[str, Any], *, restart: bool = False
    ) -> None:
        self.path = Path(path)
        self.fingerprint = json.loads(json.dumps(dict(fingerprint), sort_keys=True))
        self._frames: list[int] = []
        if restart:
            self.path.unlink(missing_ok=True)
        if self.path.exists():
            self._load_existing()
        else:
            self._create()

    # ------------------------------------------------------------------ setup
    def _create(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("wb") as fh:
            fh.write(MAGIC)
            fh.write(json.dumps(self.fingerprint, sort_keys=True).encode() + b"\n")
            fh.flush()
            os.fsync(fh.fileno())

    def _read_header(self, fh: BinaryIO) -> dict[str, Any]:
        if fh.read(len(MAGIC)) != MAGIC:
            raise PartialMismatchError(
                f"{self.path} is not a probyolox partial file; delete it or pass --restart"
            )
        try:
            stored: dict[str, Any] = json.loads(fh.readline())
        except ValueError:
            raise PartialMismatchError(f"{self.path} has a damaged header; delete it") from None
        return stored

    def _load_existing(self) -> None:
        with self.path.open("rb") as fh:
            stored = self._read_header(fh)
            if stored != self.fingerprint:
                keys = sorted(
                    k
                    for k in set(stored) | set(self.fingerprint)
                    if stored.get(k) != self.fingerprint.get(k)
                )
                raise PartialMismatchError(
                    f"{self.path} was written by a run with other settings (differs in: "
                    f"{', '.join(keys)}); rerun with the same settings to resume, or pass "
                    "--restart to discard it"
                )
            good_end = fh.tell()
            for frame, _, end in self._scan(fh):
                self._frames.append(frame)
                good_end = end
        size = self.path.stat().st_size
        if size != good_end:
            logger.warning("%s: dropping a torn tail of %d bytes", self.path, size - good_end)
            with self.path.open("r+b") as fh:
                fh.truncate(good_end)

    @staticmethod
    def _scan(fh: BinaryIO) -> Iterator[tuple[int, bytes, int]]:
        """Yield ``(frame, record bytes after the tag, end offset)`` of every intact record."""
        while True:
            tag = fh.read(len(_RECORD_TAG))
            if tag != _RECORD_TAG:
                return
            header = fh.read(_HEADER.size)
            if len(header) != _HEADER.size:
                return
            frame, n, crc = _HEADER.unpack(header)
            if n < 0:
                return
            payload = fh.read(8 * _WORDS_PER_ROW * n)
            if len(payload) != 8 * _WORDS_PER_ROW * n or zlib.crc32(payload) != crc:
                return
            yield frame, header + payload, fh.tell()

    # ------------------------------------------------------------------ state
    @property
    def frames(self) -> tuple[int, ...]:
        """Frame numbers stored so far, in order."""
        return tuple(self._frames)

    def truncate_to(self, count: int) -> None:
        """Keep only the first `count` records (to realign on batch boundaries)."""
        if count >= len(self._frames):
            return
        with self.path.open("r+b") as fh:
            self._read_header(fh)
            end = fh.tell()
            for i, (_, _, rec_end) in enumerate(self._scan(fh)):
                if i == count:
                    break
                end = rec_end
            fh.truncate(end)
        self._frames = self._frames[:count]

    # ------------------------------------------------------------------ writing
    def append(self, items: list[tuple[int, Detections]]) -> None:
        """Append records and make them durable (flush + fsync) as one batch."""
        with self.path.open("ab") as fh:
            for frame, dets in items:
                payload = _payload(dets)
                fh.write(_RECORD_TAG + _HEADER.pack(frame, len(dets), zlib.crc32(payload)))
                fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        self._frames.extend(frame for frame, _ in items)

    # ------------------------------------------------------------------ reading
    def records(self) -> Iterator[tuple[int, Detections]]:
        """Stream the stored ``(frame, Detections)`` pairs (bounded memory)."""
        with self.path.open("rb") as fh:
            self._read_header(fh)
            for frame, record, _ in self._scan(fh):
                n = _HEADER.unpack(record[: _HEADER.size])[1]
                yield frame, _decode(n, record[_HEADER.size :])

    def remove(self) -> None:
        """Delete the file (after the final output was written)."""
        self.path.unlink(missing_ok=True)
