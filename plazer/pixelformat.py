"""Camera pixel formats on the parallel video port (DVP): the bytes a sensor sends and the pixels they become.

The DVP input (:mod:`plazer.gateware.dvp`) and the sensor model (:mod:`plazer.sim.sensor`) both take their
format codes from here, and :func:`dvp_pixels` is the bit-exact reference for what the gateware hands the
pipeline.  Two bytes make one pixel in the RGB565 and YUV422 formats; ``swap`` says the sensor sends them
the other way round.

- ``RGB565``: first byte ``R4..R0 G5..G3``, second ``G2..G0 B4..B0`` (the OV7670's and OV5640's RGB565
  order).  Each channel widens to 8 bits by repeating its top bits (``r8 = r5 << 3 | r5 >> 2``), so full
  scale stays full scale; the pipeline's channel weights then apply as for any RGB888 pixel.
- ``YUV422``: first byte Y, second U or V alternately (``YUYV``; ``swap`` is ``UYVY``).  Y goes to all three
  channels, so any channel weights that sum to 256 give intensity = Y exactly.
- ``RAW8_RED``: the sensor's Bayer mosaic, one byte per photosite, RGGB (even lines ``R G R G``, odd lines
  ``G B G B``; ``swap`` is GRBG, red second).  The pipeline takes the red sites alone, every other byte of
  every other line, so a W x H mosaic is a W/2 x H/2 frame of the red channel (in all three channels, as
  Y is): for a red line laser that is the sharpest channel, and at one byte a pixel the same PCLK carries
  twice the frame rate of the two-byte formats.
"""

from __future__ import annotations

import numpy as np
from amaranth.lib import enum as hdl_enum

from . import spec


class PixelFormat(hdl_enum.IntEnum, shape=2):
    RGB565 = 0
    YUV422 = 1
    RAW8_RED = 2


BYTES_PER_PIXEL = 2  # RGB565 and YUV422


def bytes_per_pixel(fmt: PixelFormat) -> int:
    """Bytes the sensor sends per pixel of its line (per photosite in RAW8)."""
    return 1 if fmt == PixelFormat.RAW8_RED else BYTES_PER_PIXEL


def frame_size(fmt: PixelFormat, width: int, height: int) -> tuple[int, int]:
    """The pipeline's frame for a sensor frame of ``width`` x ``height``: the red sites' grid in RAW8."""
    return (width // 2, height // 2) if fmt == PixelFormat.RAW8_RED else (width, height)


def _luma(frame: np.ndarray) -> np.ndarray:
    wr, wg, wb = spec.LUMA_CHANNEL_WEIGHTS
    f = frame.astype(np.int32)
    return np.minimum(255, (wr * f[..., 0] + wg * f[..., 1] + wb * f[..., 2]) >> 8).astype(np.uint8)


def sensor_bytes(frame: np.ndarray, fmt: PixelFormat, swap: bool = False) -> np.ndarray:
    """The bytes a sensor sends for an RGB888 ``frame``: shape (height, 2 * width), line by line (RAW8:
    (height, width), each photosite's own channel of the frame's pixel there).

    What a real sensor computes for YUV is its own business (the pipeline only sees Y); this model uses the
    BT.601 weights of :data:`plazer.spec.LUMA_CHANNEL_WEIGHTS` for Y and plain BT.601 chroma for U and V.
    """
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise ValueError(f"an RGB888 frame is (height, width, 3) uint8, not {f.shape} {f.dtype}")
    h, w, _ = f.shape
    if fmt == PixelFormat.RAW8_RED:
        return _mosaic(f, swap)
    out = np.empty((h, w, 2), np.uint8)
    if fmt == PixelFormat.RGB565:
        r, g, b = (f[..., k].astype(np.uint16) for k in range(3))
        word = (r >> 3) << 11 | (g >> 2) << 5 | (b >> 3)
        out[..., 0], out[..., 1] = word >> 8, word & 0xFF
    else:
        c = f.astype(np.int32)
        u = np.clip(((-43 * c[..., 0] - 85 * c[..., 1] + 128 * c[..., 2]) >> 8) + 128, 0, 255)
        v = np.clip(((128 * c[..., 0] - 107 * c[..., 1] - 21 * c[..., 2]) >> 8) + 128, 0, 255)
        chroma = np.where(np.arange(w) % 2 == 0, u, v)  # Y0 U0 Y1 V0: U with even pixels, V with odd
        out[..., 0], out[..., 1] = _luma(f), chroma
    if swap:
        out = out[..., ::-1]
    return np.ascontiguousarray(out).reshape(h, 2 * w)


def _mosaic(f: np.ndarray, swap: bool) -> np.ndarray:
    """RGGB (GRBG with ``swap``) Bayer bytes of an RGB888 frame."""
    h, w, _ = f.shape
    if h % 2 or w % 2:
        raise ValueError(f"a Bayer mosaic has an even width and height, not {w}x{h}")
    out = np.empty((h, w), np.uint8)
    r, b = (1, 0) if swap else (0, 1)  # column of red on even lines, of blue on odd lines
    out[0::2, r::2] = f[0::2, r::2, 0]
    out[0::2, 1 - r::2] = f[0::2, 1 - r::2, 1]
    out[1::2, b::2] = f[1::2, b::2, 2]
    out[1::2, 1 - b::2] = f[1::2, 1 - b::2, 1]
    return out


def dvp_pixels(data: np.ndarray, fmt: PixelFormat, swap: bool = False) -> np.ndarray:
    """The RGB888 frame the DVP input makes of a sensor's bytes (shape (height, 2 * width), RAW8 (height,
    width)): bit-exact."""
    d = np.asarray(data, dtype=np.uint8)
    h, n = d.shape
    if fmt == PixelFormat.RAW8_RED:
        red = d[0::2, int(swap)::2][: h // 2, : n // 2]
        return np.ascontiguousarray(np.repeat(red[..., None], 3, axis=2))
    pair = d.reshape(h, n // 2, 2)
    if swap:
        pair = pair[..., ::-1]
    first, second = pair[..., 0].astype(np.uint16), pair[..., 1].astype(np.uint16)
    out = np.empty((h, n // 2, 3), np.uint8)
    if fmt == PixelFormat.RGB565:
        r5, g6, b5 = first >> 3, (first & 7) << 3 | second >> 5, second & 0x1F
        out[..., 0] = r5 << 3 | r5 >> 2
        out[..., 1] = g6 << 2 | g6 >> 4
        out[..., 2] = b5 << 3 | b5 >> 2
    else:
        out[...] = first[..., None]
    return out
