"""Synthetic frames for tests and harnesses that exercise every part of the centroid logic at once."""

from __future__ import annotations

import numpy as np

__all__ = ["lined_frame", "moving_lines"]


def lined_frame(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Ambient noise, a horizontal and a vertical line and a blob, in the red channel.

    Each line has a second segment wherever the blob crosses it, so strongest-segment selection matters, and a
    random window over such a frame finds a line, a blob or nothing: the cases a window's sums must get right.
    """
    f = rng.integers(0, 40, (height, width, 3), dtype=np.uint8)
    rows, cols = np.arange(height)[:, None], np.arange(width)[None, :]
    hline = 240 * np.exp(-((rows - (height - 1) * rng.uniform(0.1, 0.9)) ** 2) / 2.0)
    vline = 200 * np.exp(-((cols - (width - 1) * rng.uniform(0.1, 0.9)) ** 2) / 1.5)
    by, bx = rng.uniform(0, height), rng.uniform(0, width)
    blob = 160 * np.exp(-((rows - by) ** 2 + (cols - bx) ** 2) / 6.0)
    f[:, :, 0] = np.clip(f[:, :, 0] + hline + vline + blob, 0, 255).astype(np.uint8)
    return f


def moving_lines(k: int, height: int = 12, width: int = 20) -> np.ndarray:
    """Frame ``k`` of a small camera stream: dim noise, one bright row and one bright column in the red
    channel, both moved with ``k`` so consecutive frames give different positions (a frame the device
    mixed up with another shows)."""
    rng = np.random.default_rng(k)
    f = rng.integers(0, 60, (height, width, 3), dtype=np.uint8)
    f[3 + k % (height // 2), :, 0] = 250
    f[:, 2 + k % (width - 11), 0] = 250
    return f
