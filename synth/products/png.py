"""A PNG writer for drawn figures (an RGBA canvas as numpy rows), without Pillow's encoder.

The run figure from EMG is 1210 x 1276 pixels.  Pillow's PNG encoder (a filter picked for each row,
ISO/IEC 15948 section 9.6's "adaptive filtering", then deflate at level 3) took 0.043 s for it
(135 kB), on the run's critical path after the synthesis.  A plotted figure is mostly rows that
repeat the one above (white margins, frames, the vertical parts of traces), so one filter, *Up*
(filter type 2: each byte minus the byte above), takes the place of the choice; the rows are
filtered in one numpy subtraction and deflated by zlib-ng at level 2: 0.005 s, 117 kB (zlib
1.2.13 where zlib-ng is absent: 0.013 s, 143 kB).  The pixels are the same, only the bytes that
carry them differ.

The image is written as it is, 8-bit RGBA (colour type 6): dropping an opaque figure's alpha
would save 7 % of the file but cost more than the deflate (a strided copy in numpy).
The resolution goes into a pHYs chunk (pixels per metre), as matplotlib's savefig writes it, and
the writing software into a tEXt chunk.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..results.io import zlib as _zlib  # zlib-ng's deflate: 2.5x zlib 1.2's speed at level 2 on a figure (module docstring)

#: deflate level (1 fastest .. 9 smallest): 2 gives a file smaller than Pillow's level 3
LEVEL = 2

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_FILTER_UP = 2


def _chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data, CRC-32 of type and data (ISO/IEC 15948, section 5.3)."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", _zlib.crc32(data, _zlib.crc32(kind)))


def encode(rgba: np.ndarray, dpi: float | None = None, software: str | None = None, level: int = LEVEL) -> bytes:
    """The PNG file of ``rgba`` ((height, width, 4) uint8, the top row first, as
    FigureCanvasAgg.buffer_rgba gives it) as 8-bit RGBA (colour type 6), each row Up-filtered; ``dpi`` into pHYs, ``software`` into a tEXt chunk."""
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise ValueError(f"png.encode: an (height, width, 4) uint8 image, not {rgba.shape} {rgba.dtype}")
    h, w = rgba.shape[:2]
    if h == 0 or w == 0:
        raise ValueError(f"png.encode: an image of {h} x {w} pixels has nothing to write")
    rows = rgba.reshape(h, w * 4)
    raw = np.empty((h, 1 + w * 4), dtype=np.uint8)  # each row: its filter byte, then the filtered bytes
    raw[:, 0] = _FILTER_UP
    raw[0, 1:] = rows[0]  # the first row's "above" is zero (section 9.2)
    np.subtract(rows[1:], rows[:-1], out=raw[1:, 1:])  # modulo 256, as uint8 wraps
    out = [_SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))]
    if dpi is not None:  # pixels per metre, unit 1 (the metre)
        ppm = int(round(dpi / 0.0254))
        out.append(_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)))
    if software:
        out.append(_chunk(b"tEXt", b"Software\0" + software.encode("latin-1", "replace")))
    out.append(_chunk(b"IDAT", _zlib.compress(raw, level)))
    out.append(_chunk(b"IEND", b""))
    return b"".join(out)


def write(path: str | Path, rgba: np.ndarray, dpi: float | None = None, software: str | None = None) -> Path:
    """Write :func:`encode`'s PNG of ``rgba`` to ``path`` (one write of the whole file)."""
    path = Path(path)
    path.write_bytes(encode(rgba, dpi, software))
    return path


def save(fig, path: str | Path) -> Path:
    """Draw ``fig`` (a matplotlib Figure on an Agg canvas: synth.display.common.figure) and write
    it to ``path`` as PNG at the resolution it was drawn for, with its own face colour: the pixels
    that savefig writes with matplotlib's default savefig settings (the ``savefig.*`` settings are
    not read)."""
    import sys

    fig.canvas.draw()
    mpl = sys.modules["matplotlib"].__version__  # (imported by whoever drew ``fig``; this module draws nothing)
    return write(path, np.asarray(fig.canvas.buffer_rgba()), fig.dpi, f"matplotlib version {mpl}, synth.products.png")
