"""A small PNG decoder on numpy: what the protocol's frames need, without a PNG library.

It reads non-interlaced 8- and 16-bit greyscale, greyscale + alpha, RGB and RGBA images (the colour
types posebench writes, and most others write). Rows filtered with None, Sub or Up (posebench's
frames use Up) are undone with whole-row vector operations; Average and Paeth rows need a pass per
pixel, so when an image has any and Pillow is installed, Pillow decodes it instead.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Union

import numpy as np
import numpy.typing as npt

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Colour type -> samples per pixel.
_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}


class PngError(ValueError):
    """A file that is not a PNG this decoder reads; the message names the file and the field."""


def read_png(path: Union[str, Path]) -> npt.NDArray[np.generic]:
    """Decodes a PNG file: (H, W) for greyscale, (H, W, C) otherwise; uint8 or uint16."""
    path = Path(path)
    data = path.read_bytes()
    if data[:8] != _SIGNATURE:
        raise PngError(f"{path}: not a PNG (signature {data[:8]!r})")
    pos = 8
    idat = []
    header = None
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if len(body) != length:
            raise PngError(f"{path}: chunk {kind!r} truncated ({len(body)} of {length} bytes)")
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body[:13])
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + length
    if header is None:
        raise PngError(f"{path}: no IHDR chunk")
    width, height, depth, color, _compression, _filter, interlace = header
    if color not in _CHANNELS:
        raise PngError(f"{path}: colour type {color} (palette images are not read; expected 0, 2, 4 or 6)")
    if depth not in (8, 16):
        raise PngError(f"{path}: bit depth {depth} (expected 8 or 16)")
    if interlace != 0:
        raise PngError(f"{path}: interlaced PNGs are not read")
    channels = _CHANNELS[color]
    bpp = channels * depth // 8
    stride = width * bpp
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error as e:
        raise PngError(f"{path}: image data does not inflate: {e}") from e
    if len(raw) != height * (stride + 1):
        raise PngError(f"{path}: {len(raw)} bytes of image data, expected {height * (stride + 1)}")
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(height, stride + 1)
    filters = rows[:, 0]
    if filters.max(initial=0) > 4:
        raise PngError(f"{path}: unknown row filter {int(filters.max())}")
    if np.any(filters >= 3):
        try:
            from PIL import Image

            with Image.open(path) as im:
                return np.asarray(im)
        except ImportError:
            pass
    out = np.empty((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    y = 0
    while y < height:
        f = int(filters[y])
        if f == 2:
            # A run of Up rows is a running sum down the columns (uint8 arithmetic wraps mod 256).
            end = y
            while end < height and filters[end] == 2:
                end += 1
            out[y:end] = np.cumsum(rows[y:end, 1:], axis=0, dtype=np.uint8) + prev
            prev = out[end - 1]
            y = end
            continue
        line = rows[y, 1:]
        if f == 0:
            cur = line.copy()
        elif f == 1:
            cur = np.cumsum(line.reshape(width, bpp), axis=0, dtype=np.uint8).reshape(stride)
        else:
            cur = _unfilter_slow(line, prev, bpp, f)
        out[y] = cur
        prev = cur
        y += 1
    if depth == 16:
        pixels: npt.NDArray[np.generic] = out.view(">u2").astype(np.uint16)
    else:
        pixels = out
    if channels == 1:
        return pixels.reshape(height, width)
    return pixels.reshape(height, width, channels)


def _unfilter_slow(line: npt.NDArray[np.uint8], prev: npt.NDArray[np.uint8], bpp: int, f: int) -> npt.NDArray[np.uint8]:
    """Average (3) or Paeth (4), one pixel at a time."""
    x = line.astype(np.int32)
    b = prev.astype(np.int32)
    cur = np.zeros_like(x)
    for i in range(0, len(x), bpp):
        a = cur[i - bpp : i] if i >= bpp else np.zeros(bpp, dtype=np.int32)
        up = b[i : i + bpp]
        if f == 3:
            pred = (a + up) // 2
        else:
            c = b[i - bpp : i] if i >= bpp else np.zeros(bpp, dtype=np.int32)
            p = a + up - c
            pa, pb, pc = np.abs(p - a), np.abs(p - up), np.abs(p - c)
            pred = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, up, c))
        cur[i : i + bpp] = (x[i : i + bpp] + pred) & 0xFF
    return cur.astype(np.uint8)
