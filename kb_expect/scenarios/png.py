"""PNG files of camera frames, with numpy and zlib alone.

A frame is an ``H×W×3`` (RGB) or ``H×W×4`` (RGBA, the alpha dropped) ``uint8`` array, as
PyBullet's ``getCameraImage`` gives it. The file holds only the image chunks (no time, no
software name), so the same pixels give the same bytes.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "red.png"
>>> rgb = np.zeros((2, 3, 3), dtype=np.uint8); rgb[..., 0] = 255
>>> data = write_png(path, rgb).read_bytes()
>>> data[:8] == b"\\x89PNG\\r\\n\\x1a\\n", png_size(data)
(True, (3, 2))
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from kb_expect.errors import InputError

__all__ = ["write_png", "png_size"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))


def write_png(path: str | Path, image: Any, *, field: str = "frame") -> Path:
    """Write ``image`` (``H×W×3`` or ``H×W×4`` ``uint8``) as an 8-bit RGB PNG; return the path.

    Raises
    ------
    InputError
        ``image`` is not such an array (the error names ``field``).
    """
    rgb = np.asarray(image)
    if rgb.ndim != 3 or rgb.shape[2] not in (3, 4) or rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise InputError(f"expected an H×W×3 or H×W×4 image, got shape {rgb.shape}",
                         field=field)
    if rgb.dtype != np.uint8:
        raise InputError(f"expected uint8 pixels, got {rgb.dtype}", field=field)
    rgb = np.ascontiguousarray(rgb[..., :3])
    height, width = rgb.shape[:2]
    rows = np.zeros((height, 1 + 3 * width), dtype=np.uint8)  # filter byte 0 on each row
    rows[:, 1:] = rgb.reshape(height, 3 * width)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path = Path(path)
    path.write_bytes(_SIGNATURE + _chunk(b"IHDR", header)
                     + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 9))
                     + _chunk(b"IEND", b""))
    return path


def png_size(data: bytes) -> tuple[int, int]:
    """A PNG's ``(width, height)``, read from its header.

    Raises
    ------
    InputError
        ``data`` does not begin like a PNG.
    """
    if data[:8] != _SIGNATURE or data[12:16] != b"IHDR":
        raise InputError("not a PNG file", field="png")
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)
