"""PNG pictures of a state, drawn as the window draws it — numpy and zlib, no pygame."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from tui_irl.analysis.export import write_atomic
from tui_irl.base.errors import UserError
from tui_irl.base.limits import MAX_PICTURE_PIXELS
from tui_irl.core.draw import draw_frame
from tui_irl.session.log import SessionLog
from tui_irl.session.timeline import Timeline


def png_bytes(image: np.ndarray) -> bytes:
    """An ``(height, width, 3)`` uint8 RGB array as a PNG file."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError("png_bytes needs an (height, width, 3) uint8 array")
    height, width, _ = image.shape
    raw = b"".join(b"\x00" + image[y].tobytes() for y in range(height))  # filter 0 on every row

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


def read_png(data: bytes) -> np.ndarray:
    """The pixels of a PNG that :func:`png_bytes` wrote (8-bit RGB, no filters): for tests."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            width, height = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + 3 * width)
    return rows[:, 1:].reshape(height, width, 3).copy()


def snapshot(log: SessionLog, path: str | Path, *, frame: int | None = None, cell_size: int | None = None,
             heat: bool = False, force: bool = False) -> tuple[int, int]:
    """Save a PNG of the session of ``log``, drawn as the window draws it.

    The state is the one after ``frame`` step and undo records (default: the end of the log).

    Returns:
        The picture's size, ``(width, height)``.

    Raises:
        UserError: if the frame is out of range, the picture would be larger than
            :data:`~tui_irl.base.limits.MAX_PICTURE_PIXELS` or the file exists (without ``force``).
    """
    layout = log.config.layout
    size = cell_size or log.config.cell_size
    pixels = layout.rows * size * layout.cols * size
    if pixels > MAX_PICTURE_PIXELS:
        raise UserError(f"a {layout.cols * size}x{layout.rows * size} picture is {pixels / 1e6:.0f} megapixels, "
                        f"more than the {MAX_PICTURE_PIXELS / 1e6:.0f} megapixel limit; give a smaller --cell-size")
    tl = Timeline(log)
    position = len(tl) if frame is None else frame
    if not 0 <= position <= len(tl):
        raise UserError(f"--frame must be between 0 and {len(tl)} for {log.path}, not {frame}")
    q = tl.q_at(position)
    rec = tl.waiting(position)
    values = policy = None
    if heat:
        values = q.max(axis=1)
        ties = (q == values[:, None]).sum(axis=1)
        policy = [None if t == q.shape[1] else int(a) for t, a in zip(ties, q.argmax(axis=1), strict=True)]
    image = draw_frame(layout, layout.cell(tl.robot(position)), cell_size=size,
                       action=rec["action"] if rec else None, explored=bool(rec and rec["explored"]),
                       values=values, policy=policy)
    write_atomic(Path(path), png_bytes(image), force=force)
    return image.shape[1], image.shape[0]
