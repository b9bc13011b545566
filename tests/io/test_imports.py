"""utrack_core.io needs NumPy and the standard library only."""

from __future__ import annotations

import subprocess
import sys

import utrack_core.io as uio


def test_io_is_numpy_only() -> None:
    code = (
        "import sys, utrack_core.io; "
        "bad = {'torch', 'scipy', 'cv2', 'lap', 'trackeval', 'pandas', 'PIL'} & set(sys.modules); "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_public_names_exist() -> None:
    for name in uio.__all__:
        assert hasattr(uio, name), name
    assert uio.FORMAT_VERSION == 1
