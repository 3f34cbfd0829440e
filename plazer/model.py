"""Bit-exact NumPy reference model of the laser-line pipeline.

This is the executable form of ``docs/fixed-point.md``: every stage here is the integer arithmetic the gateware
performs, and the gateware tests compare against these functions array for array.  Each stage is a public
function so a gateware block can be checked against its own counterpart, and :func:`process` chains them.

Two implementations live here on purpose:

* the stage functions and :func:`process` are vectorised and use OpenCV where it stays exact (float32
  separable filtering of integers is exact while every partial sum stays below 2**24, which the spec's
  coefficient and pixel widths guarantee), so the model is fast enough to be the host fallback backend.
  :func:`process` also leaves out what provably weighs 0 (rows whose vertical pass a bound from each row's
  largest byte keeps at or below the threshold) and analyses runs over the lit pixels only.  In
  strongest-segment mode the horizontal pass of the lit rows and every line's strongest run are compiled
  loops (``plazer/_kernels.c``, exact integers, one walk over the lit rows) where that module is built, and
  the same arithmetic in NumPy where it is not;
* :func:`process_reference` / :func:`process_windows_reference` are a plain integer transcription of the spec,
  slow and obvious, used by the tests to prove the fast path equals the spec.

The model has no frame size of its own: a frame is measured as a build of some :class:`plazer.spec.Geometry`
would measure it (the position format and the widest sums follow from it), by default
:func:`plazer.spec.geometry_for` the frame, which is the default build whenever the frame fits that.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from . import spec
from .errors import ConfigError, FrameError

try:  # the fast path's inner loops, compiled (plazer/_kernels.c); without them NumPy does the same arithmetic
    from . import _kernels
except ImportError:  # pragma: no cover - every install with a C compiler builds them
    _kernels = None

__all__ = [
    "Config",
    "Positions",
    "kernel_from_sigma",
    "check_frame",
    "intensity",
    "background_intensity",
    "blur_vertical",
    "blur_horizontal",
    "blur",
    "weight",
    "centroid_sums",
    "strongest_segment_sums",
    "positions_from_sums",
    "process",
    "process_windows",
    "process_reference",
    "process_windows_reference",
    "positions_to_pixels",
]


# ----------------------------------------------------------------------------------------------------------------
# Configuration


def kernel_from_sigma(sigma: float, taps: int = spec.DEFAULT_TAPS, shift: int = spec.DEFAULT_COEF_SHIFT) -> tuple:
    """Integer symmetric Gaussian of ``taps`` coefficients that sum to exactly ``1 << shift``.

    The side taps are the sampled Gaussian scaled and rounded half up; the centre tap takes what is left, so the
    sum is exact (normalisation becomes a shift) and the kernel is symmetric by construction.  The C driver core
    computes the same formula in double precision, so both sides program identical coefficients.
    """
    _check_taps(taps)
    if not (isinstance(sigma, (int, float)) and math.isfinite(sigma) and sigma > 0):
        raise ConfigError(f"sigma must be a finite number > 0, got {sigma!r}")
    if 2.0 * sigma * sigma == 0.0:  # below ~1e-154 the square underflows and the Gaussian divides by zero
        raise ConfigError(f"sigma must be a finite number > 0 that can be squared, got {sigma!r}")
    if not (isinstance(shift, int) and spec.KERNEL_SHIFT_MIN <= shift <= spec.KERNEL_SHIFT_MAX):
        raise ConfigError(
            f"shift must be an integer in {spec.KERNEL_SHIFT_MIN}..{spec.KERNEL_SHIFT_MAX}, got {shift!r}"
        )
    half = taps // 2
    g = [math.exp(-(d * d) / (2.0 * sigma * sigma)) for d in range(half + 1)]
    total = g[0] + 2.0 * sum(g[1:])
    scale = float(1 << shift)
    side = [int(math.floor(g[d] / total * scale + 0.5)) for d in range(1, half + 1)]
    centre = (1 << shift) - 2 * sum(side)
    # Rounding a nearly flat kernel can leave the centre below its neighbours; move single units from the
    # outermost of the largest side taps into the centre until the kernel falls away from its centre again.
    while side and centre < side[0]:
        d = max(i for i, c in enumerate(side) if c == side[0])
        side[d] -= 1
        centre += 2
    if not 0 <= centre <= spec.COEF_MAX:  # pragma: no cover - impossible for taps <= 15 and shift <= 12
        raise ConfigError(f"sigma={sigma} taps={taps} shift={shift} gives a centre tap of {centre}")
    return tuple(side[::-1]) + (centre,) + tuple(side)


def _check_taps(taps: object) -> None:
    if not isinstance(taps, (int, np.integer)) or isinstance(taps, bool):
        raise ConfigError(f"taps must be an integer, got {taps!r}")
    if taps % 2 == 0 or not spec.MIN_TAPS <= taps <= spec.MAX_TAPS:
        raise ConfigError(f"taps must be odd and in {spec.MIN_TAPS}..{spec.MAX_TAPS}, got {taps}")


@dataclass(frozen=True)
class Config:
    """Everything the pipeline is programmed with at run time (what the CSR bank holds).

    ``kernel`` is the full list of taps; its length is the kernel size and sets the border band.  A device
    elaborated for more taps than the kernel has runs it zero-padded, which the host does with :meth:`padded`.
    """

    threshold: int = spec.DEFAULT_THRESHOLD
    min_weight: int = spec.DEFAULT_MIN_WEIGHT
    channel_weights: tuple = spec.DEFAULT_CHANNEL_WEIGHTS
    kernel: tuple = field(default_factory=lambda: kernel_from_sigma(spec.DEFAULT_SIGMA, spec.DEFAULT_TAPS))
    shift: int = spec.DEFAULT_COEF_SHIFT
    weight_mode: spec.WeightMode = spec.WeightMode.SUBPIXEL
    segment_mode: spec.SegmentMode = spec.SegmentMode.STRONGEST

    def __post_init__(self) -> None:
        object.__setattr__(self, "kernel", tuple(int(c) for c in self.kernel))
        object.__setattr__(self, "channel_weights", tuple(int(c) for c in self.channel_weights))
        try:
            object.__setattr__(self, "weight_mode", spec.WeightMode(self.weight_mode))
        except ValueError:
            raise ConfigError(f"weight_mode must be one of {[m.name for m in spec.WeightMode]}") from None
        try:
            object.__setattr__(self, "segment_mode", spec.SegmentMode(self.segment_mode))
        except ValueError:
            raise ConfigError(f"segment_mode must be one of {[m.name for m in spec.SegmentMode]}") from None
        self.validate()

    @classmethod
    def from_sigma(cls, sigma: float = spec.DEFAULT_SIGMA, taps: int = spec.DEFAULT_TAPS, **kw: object) -> Config:
        """The usual way to build a config: a Gaussian of ``sigma`` pixels over ``taps`` taps."""
        shift = int(kw.pop("shift", spec.DEFAULT_COEF_SHIFT))
        return cls(kernel=kernel_from_sigma(sigma, taps, shift), shift=shift, **kw)

    @property
    def taps(self) -> int:
        return len(self.kernel)

    def padded(self, taps: int) -> Config:
        """The same filter on a device with ``taps`` taps: zero outer taps (the border band grows with it)."""
        _check_taps(taps)
        if taps < self.taps:
            raise ConfigError(f"kernel of {self.taps} taps does not fit a device with {taps} taps")
        pad = (taps - self.taps) // 2
        kernel = (0,) * pad + self.kernel + (0,) * pad
        return Config(**{**self.__dict__, "kernel": kernel})

    def validate(self) -> None:
        _check_taps(len(self.kernel))
        k = self.kernel
        if any(c < 0 or c > spec.COEF_MAX for c in k):
            raise ConfigError(f"kernel coefficients must be integers in 0..{spec.COEF_MAX}, got {k}")
        if tuple(k) != tuple(k[::-1]):
            raise ConfigError(f"kernel must be symmetric, got {k}")
        if not 0 <= self.shift <= spec.SHIFT_MAX:
            raise ConfigError(f"shift must be in 0..{spec.SHIFT_MAX}, got {self.shift}")
        if not 0 <= self.threshold <= spec.THRESHOLD_MAX:
            raise ConfigError(f"threshold must be in 0..{spec.THRESHOLD_MAX}, got {self.threshold}")
        # the widest field any build has; a build's own (narrower) field is checked against the frame's geometry
        mw_max = (1 << spec.LARGEST_GEOMETRY.min_weight_bits) - 1
        if not 0 <= self.min_weight <= mw_max:
            raise ConfigError(f"min_weight must be in 0..{mw_max}, got {self.min_weight}")
        cw = self.channel_weights
        if len(cw) != 3 or any(w < 0 or w > spec.CHANNEL_WEIGHT_MAX for w in cw):
            raise ConfigError(f"channel_weights must be three integers in 0..{spec.CHANNEL_WEIGHT_MAX}, got {cw}")


@dataclass(frozen=True)
class Positions:
    """What the pipeline returns for one frame or window: 16-bit fixed-point positions with ``frac_bits``
    fraction bits (the build's :attr:`plazer.spec.Geometry.pos_frac_bits`), ``spec.POS_NO_RETURN`` where
    nothing is lit.

    Without a ``window``, ``columns[c]`` is the laser row in image column ``c`` (horizontal line) and
    ``rows[r]`` the laser column in image row ``r`` (vertical line).  For a window, ``columns`` holds its
    columns ``x0..x1-1`` (empty unless its axis has COLS) and ``rows`` its rows ``y0..y1-1`` (empty unless it
    has ROWS); positions are in frame coordinates either way.  Equality compares the numbers and their format
    (the same integers in two formats are different positions), not the window they came from.
    """

    columns: np.ndarray  # uint16, shape (width,)
    rows: np.ndarray  # uint16, shape (height,)
    frac_bits: int = 6
    window: spec.Window | None = None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Positions):
            return NotImplemented
        return (self.frac_bits == other.frac_bits and np.array_equal(self.columns, other.columns)
                and np.array_equal(self.rows, other.rows))

    __hash__ = None  # type: ignore[assignment]

    def column_rows(self) -> np.ndarray:
        """Column positions in pixels (float64), NaN where there is no return."""
        return positions_to_pixels(self.columns, self.frac_bits)

    def row_columns(self) -> np.ndarray:
        """Row positions in pixels (float64), NaN where there is no return."""
        return positions_to_pixels(self.rows, self.frac_bits)


def positions_to_pixels(pos: np.ndarray, frac_bits: int = 6) -> np.ndarray:
    """Fixed-point positions with ``frac_bits`` fraction bits -> float pixels, NaN for the sentinel."""
    pos = np.asarray(pos)
    out = pos.astype(np.float64) / (1 << frac_bits)
    out[pos == spec.POS_NO_RETURN] = np.nan
    return out


# ----------------------------------------------------------------------------------------------------------------
# Stages


def check_frame(frame: object) -> np.ndarray:
    """Validate an RGB888 frame: ``uint8`` array of shape (height, width, 3), 1..``spec.MAX_FRAME`` each way
    (whether a particular build holds it is :meth:`plazer.spec.Geometry.check`'s business)."""
    if not isinstance(frame, np.ndarray):
        raise FrameError(f"frame must be a numpy array, got {type(frame).__name__}")
    if frame.dtype != np.uint8:
        raise FrameError(f"frame must have dtype uint8 (RGB888), got {frame.dtype}")
    if frame.ndim != 3 or frame.shape[2] != spec.CHANNELS:
        raise FrameError(f"frame must have shape (height, width, 3), got {frame.shape}")
    h, w = frame.shape[:2]
    if not (spec.MIN_HEIGHT <= h <= spec.MAX_FRAME and spec.MIN_WIDTH <= w <= spec.MAX_FRAME):
        raise FrameError(
            f"frame is {w}x{h}; the pipeline takes {spec.MIN_WIDTH}x{spec.MIN_HEIGHT} up to "
            f"{spec.MAX_FRAME}x{spec.MAX_FRAME} (width x height)"
        )
    return frame


def intensity(frame: np.ndarray, channel_weights: Sequence[int] = spec.DEFAULT_CHANNEL_WEIGHTS) -> np.ndarray:
    """``I = min(255, (wr*R + wg*G + wb*B) >> 8)`` as uint8, shape (height, width)."""
    frame = check_frame(frame)
    i = _pass_through_channel(channel_weights)
    if i is not None:
        return cv2.extractChannel(frame, i) if frame.size > 12 else np.ascontiguousarray(frame[:, :, i])
    wr, wg, wb = (int(w) for w in channel_weights)
    acc = frame[:, :, 0].astype(np.int32) * wr
    acc += frame[:, :, 1].astype(np.int32) * wg
    acc += frame[:, :, 2].astype(np.int32) * wb
    acc >>= spec.INTENSITY_SHIFT
    np.minimum(acc, spec.INTENSITY_MAX, out=acc)
    return acc.astype(np.uint8)


def _pass_through_channel(channel_weights: Sequence[int]) -> int | None:
    """The channel whose value is the intensity unchanged (its weight is one, the others 0), if there is one."""
    one = 1 << spec.INTENSITY_SHIFT
    weights = tuple(int(w) for w in channel_weights)
    if sum(weights) == one and one in weights:
        return weights.index(one)
    return None


def _normalise(acc: np.ndarray, shift: int) -> np.ndarray:
    """``min(255, (acc + round) >> shift)`` on exact-integer float32 data (division by 2**shift is exact)."""
    rnd = (1 << shift) >> 1
    out = np.floor((acc + np.float32(rnd)) * np.float32(1.0 / (1 << shift)))
    np.minimum(out, np.float32(spec.INTENSITY_MAX), out=out)
    return out


def _fast_pass_is_exact(kernel: Sequence[int], shift: int) -> bool:
    """Whether OpenCV's 8-bit filter can compute the pass exactly (see :func:`_pass`).

    With the kernel pre-scaled by ``2**-shift`` every partial sum is a multiple of ``2**-(shift+2)`` no larger
    than ``255 * sum(k) / 2**shift + 1``; float32 holds all of them exactly while that takes under 24 bits.
    Kernels from :func:`kernel_from_sigma` always qualify; odd hand-made ones fall back to the slow path.
    """
    return shift >= 1 and (spec.INTENSITY_MAX * sum(kernel) + (1 << shift)) * 4 < (1 << 24)


def _zero_band(out: np.ndarray, h: int, axis: int) -> np.ndarray:
    """Apply the valid-only border rule: the ``h`` wide band at both ends of ``axis`` is 0."""
    n = out.shape[axis]
    if 2 * h >= n:
        out[...] = 0
    elif h and axis == 0:
        out[:h] = 0
        out[n - h :] = 0
    elif h:
        out[:, :h] = 0
        out[:, n - h :] = 0
    return out


def _pass(img: np.ndarray, kernel: Sequence[int], shift: int, axis: int) -> np.ndarray:
    """One 1-D pass over a uint8 image; uint8 result, zero where the window is incomplete.

    Fast path: OpenCV filters uint8 -> uint8 through float32 and rounds half to even on output.  Adding
    ``0.25 / 2**shift`` turns that rounding into exactly ``floor((acc + 2**(shift-1)) / 2**shift)`` because the
    true value's fraction is a multiple of ``2**-shift`` and so never lands on a tie; saturation gives the clamp.
    """
    h = len(kernel) // 2
    if _fast_pass_is_exact(kernel, shift):
        k = (np.asarray(kernel, dtype=np.float32) / np.float32(1 << shift)).reshape(-1, 1)
        delta = 0.25 / (1 << shift)
        if axis == 0:
            one = np.ones((1, 1), dtype=np.float32)
            out = cv2.sepFilter2D(img, cv2.CV_8U, one, k, delta=delta, borderType=cv2.BORDER_CONSTANT)
        else:  # a one-row filter2D is the faster horizontal filter here, and rounds the same way
            out = cv2.filter2D(img, cv2.CV_8U, k.reshape(1, -1), delta=delta, borderType=cv2.BORDER_CONSTANT)
        return _zero_band(out, h, axis)
    k = np.asarray(kernel, dtype=np.float32)
    one = np.ones(1, dtype=np.float32)
    kx, ky = (one, k) if axis == 0 else (k, one)
    acc = cv2.sepFilter2D(img.astype(np.float32), cv2.CV_32F, kx, ky, borderType=cv2.BORDER_CONSTANT)
    return _zero_band(_normalise(acc, shift), h, axis).astype(np.uint8)


def blur_vertical(img: np.ndarray, kernel: Sequence[int], shift: int) -> np.ndarray:
    """Vertical pass over an intensity image: rows outside ``[h, height-1-h]`` are 0. Returns uint8."""
    return _pass(img, kernel, shift, axis=0)


def blur_horizontal(img: np.ndarray, kernel: Sequence[int], shift: int) -> np.ndarray:
    """Horizontal pass over the vertical pass's output: columns outside ``[h, width-1-h]`` are 0. uint8."""
    return _pass(img, kernel, shift, axis=1)


def blur(img: np.ndarray, kernel: Sequence[int], shift: int) -> np.ndarray:
    """Separable blur, vertical then horizontal, with the valid-only border rule. Returns uint8."""
    return _pass(_pass(img, kernel, shift, axis=0), kernel, shift, axis=1)


def weight(
    blurred: np.ndarray, threshold: int, mode: spec.WeightMode = spec.WeightMode.SUBPIXEL
) -> np.ndarray:
    """Per-pixel weight as uint8: ``max(0, B - t)`` (sub-pixel) or ``B >= t`` (binary)."""
    if spec.WeightMode(mode) is spec.WeightMode.BINARY:
        return (blurred >= threshold).astype(np.uint8)
    # cv2.subtract saturates at 0, which is exactly max(0, B - t); OpenCV would take a 1x1..4x1 array for a
    # scalar, so tiny frames use max(B, t) - t, which never wraps in uint8.
    if blurred.size > 4:
        return cv2.subtract(blurred, int(threshold))
    t = np.uint8(threshold)
    return np.maximum(blurred, t) - t


def centroid_sums(w: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """``(S0, S1)`` per column (``axis=0``, index = row) or per row (``axis=1``, index = column), int64."""
    return _sums(w, w.astype(np.float32), axis)


def _sums(
    w: np.ndarray, wf: np.ndarray, axis: int, index: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Both sums as one float32 matrix product with ``[1, index]`` (``index`` defaults to ``0..n-1``).

    float32 is exact while every partial sum is an integer below 2**24: always for S0 (< 2**18), and for S1
    while ``max(S0) * max(index)`` is; a frame past that (bright almost everywhere) is redone in float64.
    """
    n = w.shape[axis]
    idx = np.arange(n) if index is None else np.asarray(index)
    basis = np.ones((2, n), dtype=np.float32)
    basis[1] = idx
    both = basis @ wf if axis == 0 else (wf @ basis.T).T
    s0 = both[0].astype(np.int64)
    if int(s0.max(initial=0)) * int(idx.max(initial=0)) >= (1 << 24):
        idx_d = idx.astype(np.float64)
        wd = w.astype(np.float64)
        return s0, (idx_d @ wd if axis == 0 else wd @ idx_d).astype(np.int64)
    return s0, both[1].astype(np.int64)


def _strongest_runs(buf: np.ndarray, line_starts: np.ndarray, line_ends: np.ndarray) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per line of a flat weight buffer: where its strongest run starts and that run's sums, exact in int64.

    ``buf`` (uint8, 1-D) holds the lines ``line_starts[i]..line_ends[i]-1``, each followed by a dark pixel, so
    two lit pixels next to each other in ``buf`` are neighbours in one line; its last pixel is lit and in no
    line (a sentinel run, so every line's runs end before some run).  Returns, per line, ``(start, S0, M)``:
    the flat index of its strongest run's first pixel, that run's ``S0`` and ``M = sum(w * index)`` (the
    caller turns an index into a position), and ``has`` (the line holds a lit pixel; the other three are
    meaningless where it does not).

    ``cv2.findNonZero`` walks the buffer once and returns only the lit pixels (a few per cent of a real frame),
    so everything after it costs in proportion to the laser line, not to the image: a step other than one
    between consecutive lit indices starts a run and ``reduceat`` adds each run up (both sums in one int64,
    ``S0`` above ``M``, whenever no run's sums can reach each other's bits).  The gateware replaces
    its best run only on a strictly larger sum, so the earliest run wins a tie: a run's score is ``S0``
    shifted up minus the run's index, and the largest score of a line is its first run with the largest
    ``S0``.
    """
    pts = cv2.findNonZero(buf.reshape(1, -1))
    # a 1 x N image: every point is (index, 0), which read as one little-endian int64 is the index itself
    idx = pts.view(np.int64).ravel() if np.little_endian else pts.reshape(-1, 2)[:, 0].astype(np.int64)
    value = buf.take(idx).astype(np.int64)
    first = np.empty(len(idx), dtype=bool)  # a run's first pixel: not the one after the pixel before
    first[0] = True
    np.not_equal(idx[1:] - idx[:-1], 1, out=first[1:])
    starts = first.nonzero()[0]
    s0_max = spec.INTENSITY_MAX * len(idx)  # no run weighs more than every lit pixel at full weight
    low = (s0_max * len(buf)).bit_length()  # nor reaches a larger M
    if low + s0_max.bit_length() < 63:
        value *= idx + (1 << low)
        both = np.add.reduceat(value, starts)
        run_s0 = both >> low
        run_m = both & ((1 << low) - 1)
    else:  # pragma: no cover - a buffer of millions of lit pixels
        run_s0 = np.add.reduceat(value, starts)
        value *= idx
        run_m = np.add.reduceat(value, starts)
    run_start = idx.take(starts)
    # The runs of line i are firsts[i]..firsts[i+1]-1 (the sentinel closes the last line); an empty line reads
    # the next line's first run, which starts past its end.
    firsts = run_start.searchsorted(line_starts)
    bits = len(starts).bit_length()
    score = run_s0 << bits
    score -= np.arange(len(starts))
    best = np.maximum.reduceat(score, firsts)
    np.negative(best, out=best)
    best &= (1 << bits) - 1
    start = run_start.take(best)
    return start, run_s0.take(best), run_m.take(best), start < line_ends


def strongest_segment_sums(w: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Like :func:`centroid_sums` but only over the run of ``w > 0`` with the largest ``S0`` per line.

    The gateware keeps a running run and the best run per column and replaces the best only on a strictly
    larger sum, so the earliest (topmost / leftmost) run wins a tie; this does the same over the lit pixels.
    """
    m = w.T if axis == 0 else w
    n_lines, n = m.shape
    buf = np.zeros(n_lines * (n + 1) + 1, dtype=np.uint8)
    buf[:-1].reshape(n_lines, n + 1)[:, :n] = m
    buf[-1] = 1
    starts, ends, _ = _line_layout(n_lines, n + 1, 0, 0)
    _, s0, m1, has = _strongest_runs(buf, starts, ends)
    s0 *= has
    m1 -= s0 * starts
    m1 *= has
    return s0, m1


@functools.lru_cache(maxsize=64)
def _line_layout(n1: int, stride1: int, n2: int, stride2: int) -> tuple[np.ndarray, np.ndarray, int]:
    """``n1`` lines ``stride1`` apart, then ``n2`` lines ``stride2`` apart: their starts and ends (each line is
    one shorter than its stride, the rest dark) and the buffer size with the sentinel (arrays read only: the
    same frame size and number of lit rows recur from frame to frame)."""
    n = n1 * stride1
    starts = np.concatenate((np.arange(n1, dtype=np.int64) * stride1, n + np.arange(n2, dtype=np.int64) * stride2))
    ends = starts + np.concatenate((np.full(n1, stride1 - 1, dtype=np.int64), np.full(n2, stride2 - 1, dtype=np.int64)))
    starts.flags.writeable = ends.flags.writeable = False
    return starts, ends, n + n2 * stride2 + 1


def positions_from_sums(s0: np.ndarray, s1: np.ndarray, min_weight: int, frac_bits: int = 6) -> np.ndarray:
    """``((S1 << frac_bits) + S0 // 2) // S0`` as uint16, the sentinel where ``S0 < max(1, min_weight)``."""
    s0 = np.asarray(s0, dtype=np.int64)
    s1 = np.asarray(s1, dtype=np.int64)
    none = s0 < max(1, int(min_weight))
    den = np.maximum(s0, 1)
    pos = s1 << frac_bits
    pos += den >> 1
    pos //= den
    pos[none] = spec.POS_NO_RETURN
    return pos.astype(np.uint16)


@functools.lru_cache(maxsize=16)
def _pass_taps(kernel: tuple, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """A fast pass's constant filter taps (read only): ``[[1]]`` and the kernel scaled by ``2**-shift``."""
    one = np.ones((1, 1), dtype=np.float32)
    k = (np.asarray(kernel, dtype=np.float32) / np.float32(1 << shift)).reshape(-1, 1)
    one.flags.writeable = k.flags.writeable = False
    return one, k


def _rows_above(img: np.ndarray, threshold: int) -> np.ndarray:
    """Which rows of ``img`` hold a value above ``threshold`` (bool, one per row)."""
    return img.max(axis=1) > threshold


@functools.lru_cache(maxsize=64)
def _rows_only(config: Config) -> bool:
    """Whether :func:`_lit_rows_weights` can leave out the rows no value above the threshold reaches (asked per
    frame of a config that rarely changes, hence the cache)."""
    k, s = config.kernel, config.shift
    return config.weight_mode is spec.WeightMode.SUBPIXEL and _fast_pass_is_exact(k, s) and sum(k) <= (1 << s)


@functools.lru_cache(maxsize=64)
def _band_channel(config: Config) -> int | None:
    """The frame channel :func:`_lit_rows_weights` can read its band straight from, if any."""
    return _pass_through_channel(config.channel_weights) if _rows_only(config) else None


# Segments of candidate rows with more rows than this between them are read from the frame separately: one more
# copy call costs about what filtering this many rows does.
_SEGMENT_GAP = 8


def _candidate_segments(img: np.ndarray, kernel: tuple, shift: int, threshold: int) -> tuple[
        np.ndarray, list[tuple[int, int]]]:
    """``(candidate, segments)``: which frame rows the vertical pass can lift above ``threshold`` (bool per
    row), and the row ranges ``[a, b)`` of ``img`` (2-D, a row of bytes per frame row) their windows read.

    A coefficient is never negative, so a row's vertical pass is at most that of the rows' largest bytes:
    ``(sum(k[i] * peak[r - h + i]) + round) >> shift`` bounds every pixel of row ``r``.  That reads the frame
    once and leaves out the rows near texture that is only bright in single pixels, which a bound by the
    largest byte within ``h`` rows would keep.  Segments at most :data:`_SEGMENT_GAP` rows apart are one (the
    rows between are read and filtered, then left dark).
    """
    height = img.shape[0]
    h = len(kernel) // 2
    if height <= 2 * h:
        return np.zeros(height, dtype=bool), []
    peak = img.max(axis=1)
    bound = np.convolve(peak, _kernel_array(kernel), mode="same")  # symmetric: the same as a correlation
    candidate = bound >= ((threshold + 1) << shift) - ((1 << shift) >> 1)
    candidate[:h] = False
    candidate[height - h :] = False
    rows = candidate.nonzero()[0]
    if len(rows) == 0:
        return candidate, []
    breaks = ((rows[1:] - rows[:-1]) > _SEGMENT_GAP + 2 * h + 1).nonzero()[0].tolist()
    rows = rows.tolist()
    firsts = [rows[0]] + [rows[i + 1] for i in breaks]
    lasts = [rows[i] for i in breaks] + [rows[-1]]
    return candidate, [(a - h, b + h + 1) for a, b in zip(firsts, lasts)]


@functools.lru_cache(maxsize=16)
def _kernel_array(kernel: tuple) -> np.ndarray:
    """The integer taps as an array (read only), for the row bound of :func:`_candidate_segments`."""
    k = np.asarray(kernel, dtype=np.int64)
    k.flags.writeable = False
    return k


def _no_rows(width: int) -> tuple[np.ndarray, np.ndarray, None]:
    """:func:`_lit_rows_weights` of a frame where nothing can be lit."""
    return np.zeros(0, dtype=np.int32), np.zeros((width, 0), dtype=np.uint8), None


def _into(out: np.ndarray, dst: np.ndarray) -> None:
    """Make sure an OpenCV result landed in ``dst``: OpenCV writes into an output of the right shape and type
    and returns that same array, and would only allocate a new one (then copied here) for one that does not fit."""
    if out is not dst:  # pragma: no cover - the shapes and types always match
        np.copyto(dst, out)


def _lit_band(img: np.ndarray, config: Config, channel: int | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """``(rows, band)``: the frame rows that can be lit (and some that cannot) and their vertical pass
    (``band[i]`` is frame row ``rows[i]``, zero in a row that cannot weigh anything); every other frame row
    weighs 0 everywhere.  ``None`` when no row can be lit.  Only for :func:`_rows_only` configurations.  With a
    ``channel``, ``img`` is the RGB888 frame whose intensity is that channel unchanged, and only the rows the
    blur needs are taken out of it.

    In sub-pixel mode with a kernel that sums to at most ``2**shift``, a pass is at most the weighted mean of its
    window (rounded), so the vertical pass can pass the threshold only in the rows :func:`_candidate_segments`
    finds, and it runs over their segments alone, copied one after another (a row whose window reaches into the next
    segment reads the wrong rows, and is never a candidate).  Only a candidate row whose vertical pass passes the
    threshold can weigh anything, so only those rows (the laser line, a reflection: a few per cent of a real frame)
    are kept for the horizontal pass.  Each group of consecutive lit rows comes with the row after it, dark, so
    wherever ``rows`` skips a frame row the row before the gap is dark everywhere: runs along a column never
    join across the gap.
    """
    k, s, t = config.kernel, config.shift, config.threshold
    height, width = img.shape[:2]
    # With a channel, a row's largest byte bounds that channel's: one read of the frame (no copy) bounds the
    # rows, and only their segments are taken out of the frame
    candidate, segments = _candidate_segments(img if channel is None else img.reshape(height, -1), k, s, t)
    if not segments:
        return None
    if len(segments) == 1:
        (a, b), = segments
        src = img[a:b] if channel is None else cv2.extractChannel(img[a:b], channel)
        frame_rows = np.arange(a, b)
    else:
        sizes = [b - a for a, b in segments]
        src = np.empty((sum(sizes), width), dtype=np.uint8)
        at = 0
        for (a, b), n in zip(segments, sizes):
            if channel is None:
                src[at : at + n] = img[a:b]
            else:
                _into(cv2.extractChannel(img[a:b], channel, dst=src[at : at + n]), src[at : at + n])
            at += n
        frame_rows = np.concatenate([np.arange(a, b) for a, b in segments])
    one, kv = _pass_taps(k, s)
    band = cv2.sepFilter2D(src, cv2.CV_8U, one, kv, delta=0.25 / (1 << s), borderType=cv2.BORDER_CONSTANT)
    lit = _rows_above(band, t)
    lit &= candidate.take(frame_rows)
    taken = lit.copy()
    taken[1:] |= lit[:-1]  # the row after a lit one: a row of the same segment, a candidate's window being in it
    taken = taken.nonzero()[0]
    if len(taken) == 0:
        return None
    rows = band.take(taken, axis=0)
    rows[~lit.take(taken)] = 0  # the rows after: dark (a non-candidate reads the wrong rows, or passes nothing)
    return frame_rows.take(taken).astype(np.int32), rows


def _lit_rows_weights(img: np.ndarray, config: Config, channel: int | None = None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray | None]:
    """``(rows, wt, lines)``: the frame rows that can be lit (and some that cannot) and their weights, transposed
    (``wt[c, i]`` is the weight of frame row ``rows[i]`` in column ``c``); every other frame row weighs 0
    everywhere.  ``lines`` is ``None`` or the flat buffer ``wt`` is a view of, laid out for
    :func:`_strongest_window_sums` (so the whole frame's weights are not copied into one).

    :func:`_rows_only` configurations take only :func:`_lit_band`'s rows through the horizontal pass, which
    runs as a vertical pass over the transposed rows (OpenCV's faster direction) with the threshold subtracted
    in its delta, so OpenCV's saturation at 0 gives ``max(0, B - t)``, straight into ``lines``.  Other
    configurations compute the whole weight image (no gaps).
    """
    k, s, t = config.kernel, config.shift, config.threshold
    height, width = img.shape[:2]
    if not _rows_only(config):
        w = weight(blur(img, k, s), t, config.weight_mode)
        return np.arange(height, dtype=np.int32), np.ascontiguousarray(w.T), None
    lit = _lit_band(img, config, channel)
    if lit is None:
        return _no_rows(width)
    frame_rows, rows = lit
    n = len(frame_rows)
    one, kv = _pass_taps(k, s)
    # OpenCV's vertical filter runs 32 pixels at a time and the rest one by one: dark columns up to a multiple
    # of 32 cost less than the tail they replace, and at least one keeps each column's line apart from the next
    stride = -(-(n + 1) // 32) * 32
    src = np.zeros((width, stride), dtype=np.uint8)
    cv2.transpose(rows, dst=src[:, :n])
    lines = np.empty(width * stride + n * (width + 1) + 1, dtype=np.uint8)
    cols = lines[: width * stride].reshape(width, stride)
    _into(cv2.sepFilter2D(src, cv2.CV_8U, one, kv, dst=cols, delta=0.25 / (1 << s) - t,
                          borderType=cv2.BORDER_CONSTANT), cols)
    return frame_rows, _zero_band(cols, h=len(k) // 2, axis=0)[:, :n], lines


def _lit_row_weights(img: np.ndarray, config: Config, channel: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, w)`` for the compiled path: like :func:`_lit_rows_weights` but not transposed (``w[i]`` is
    the weights of frame row ``rows[i]``), the horizontal pass and the weight done by ``_kernels.weights``."""
    k, s, t = config.kernel, config.shift, config.threshold
    height, width = img.shape[:2]
    if not _rows_only(config):
        return np.arange(height, dtype=np.int32), weight(blur(img, k, s), t, config.weight_mode)
    lit = _lit_band(img, config, channel)
    if lit is None:
        return np.zeros(0, dtype=np.int32), np.zeros((0, width), dtype=np.uint8)
    frame_rows, band = lit
    w = np.empty_like(band)
    _kernels.weights(band, k, s, t, w)
    return frame_rows, w


def _geometry(geometry: spec.Geometry | None, width: int, height: int, config: Config) -> spec.Geometry:
    """The build the frame is measured as; refuses what that build could not take (ConfigError)."""
    geometry = spec.geometry_for(width, height) if geometry is None else geometry
    geometry.check(width, height)
    if config.min_weight >= 1 << geometry.min_weight_bits:
        raise ConfigError(f"min_weight {config.min_weight} does not fit a {geometry} build's "
                          f"{geometry.min_weight_bits}-bit field")
    return geometry


@functools.lru_cache(maxsize=16)
def _full_window(width: int, height: int) -> spec.Window:
    """The default window (windows are frozen, so one per frame size serves every frame)."""
    return spec.Window.full(width, height)


def _windows(windows: Sequence[spec.Window] | None, width: int, height: int) -> list[spec.Window]:
    """The windows that are on, each checked against the frame (the gateware's ``bad_config`` rule)."""
    windows = [_full_window(width, height)] if windows is None else list(windows)
    if len(windows) > spec.MAX_WINDOWS:
        raise ConfigError(f"at most {spec.MAX_WINDOWS} windows, got {len(windows)}")
    on = [w for w in windows if w.on]
    if not on:
        raise ConfigError("at least one window must be on (axis cols, rows or both)")
    for w in on:
        w.check(width, height)
    return on


def _strongest_window_sums(w: np.ndarray, wrows: np.ndarray, x0: int,
                           lines: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(S0, S1)`` of the strongest run of each window column (``w``'s rows, in order) and then of each frame
    row ``wrows`` holds (``w``'s columns), from one pass over the lit pixels of both axes (:func:`_strongest_runs`).

    One flat buffer holds ``w`` (the columns as lines) and its transpose (the rows as lines), each line
    followed by a dark pixel.  A column's neighbours in ``w`` are neighbours in the frame only within a group
    of consecutive ``wrows``; :func:`_lit_rows_weights` leaves the last row of every group but the last one
    dark, and a window only ever drops rows from either end, so runs never join across a gap.  ``lines`` is
    the buffer :func:`_lit_rows_weights` made ``w`` in (the whole frame): its columns are lines already, each
    followed by dark pixels, and only the rows are written after them.
    """
    nx, n_rows = w.shape
    if n_rows == 0:
        zero = np.zeros(nx, dtype=np.int64)
        return zero, zero
    if lines is None:
        stride = n_rows + 1
        lines = np.empty(nx * stride + n_rows * (nx + 1) + 1, dtype=np.uint8)
        cols = lines[: nx * stride].reshape(nx, stride)
        np.copyto(cols[:, :n_rows], w)
        cols[:, n_rows] = 0
    else:
        stride = w.strides[0]
    starts, ends, size = _line_layout(nx, stride, n_rows, nx + 1)
    by_row = lines[nx * stride : size - 1].reshape(n_rows, nx + 1)
    cv2.transpose(w, dst=by_row[:, :nx])
    by_row[:, nx] = 0
    lines[-1] = 1
    start, s0, m, has = _strongest_runs(lines, starts, ends)
    s0 *= has
    # the position of each best run's first pixel: a row's is its column, a column's the frame row it holds
    pos = start - starts
    pos[:nx] = wrows.take(pos[:nx], mode="clip")  # (garbage where a column has no run)
    if x0:
        pos[nx:] += x0
    start -= pos
    m -= s0 * start
    m *= has
    return s0, m


def _window_result(s0: np.ndarray, s1: np.ndarray, wrows: np.ndarray, height: int, win: spec.Window,
                   config: Config, frac_bits: int) -> Positions:
    """A window's :class:`Positions` from its sums: the window's columns first, then the frame rows ``wrows``
    holds (every other row of the window has no return)."""
    nx = win.x1 - win.x0
    pos = positions_from_sums(s0, s1, config.min_weight, frac_bits)
    rows_out = pos[:0]
    if win.has_rows:
        out = np.full(height, spec.POS_NO_RETURN, dtype=np.uint16)
        out[wrows] = pos[nx:]
        rows_out = out[win.y0:win.y1]
    return Positions(columns=pos[:nx] if win.has_cols else pos[:0], rows=rows_out, frac_bits=frac_bits, window=win)


def _window_positions(rows: np.ndarray, wt: np.ndarray, lines: np.ndarray | None, height: int, win: spec.Window,
                      config: Config, frac_bits: int) -> Positions:
    """One window's positions from the frame's lit rows and their transposed weights (see
    :func:`_lit_rows_weights`): only the rows inside the window and its columns take part, which is exactly
    "a pixel outside the window weighs 0 for it"."""
    x0, y0, x1, y1 = win.x0, win.y0, win.x1, win.y1
    if x0 == 0 and x1 == wt.shape[0] and (rows.size == 0 or (rows[0] >= y0 and rows[-1] < y1)):
        wrows, w = rows, wt  # the whole frame (the default): no copy of the weights
    else:
        lines = None
        inside = np.flatnonzero((rows >= y0) & (rows < y1))
        wrows = rows.take(inside)
        w = np.ascontiguousarray(wt[x0:x1].take(inside, axis=1))
    # Sums per line: the window's columns first, then the rows wrows holds.
    if config.segment_mode is spec.SegmentMode.STRONGEST:
        s0, s1 = _strongest_window_sums(w, wrows, x0, lines)
    else:
        wf = w.astype(np.float32)
        c_s0, c_s1 = _sums(w, wf, 1, index=wrows)  # per window column: over the rows w holds
        r_s0, r_s1 = _sums(w, wf, 0, index=np.arange(x0, x1))  # per row w holds: over the window's columns
        s0, s1 = np.concatenate((c_s0, r_s0)), np.concatenate((c_s1, r_s1))
    return _window_result(s0, s1, wrows, height, win, config, frac_bits)


@functools.lru_cache(maxsize=64)
def _indices(start: int, stop: int) -> np.ndarray:
    """``start..stop-1`` as uint32 (read only): a window's column numbers, the same from frame to frame."""
    out = np.arange(start, stop, dtype=np.uint32)
    out.flags.writeable = False
    return out


def _compiled_window_positions(rows: np.ndarray, w: np.ndarray, height: int, win: spec.Window, config: Config,
                               frac_bits: int) -> Positions:
    """:func:`_window_positions` from :func:`_lit_row_weights`' rows: each window column's strongest run
    along the rows ``rows`` holds, and each such row's strongest run along the window's columns, both by
    ``_kernels.column_runs`` (the rows' runs over the transposed weights)."""
    x0, y0, x1, y1 = win.x0, win.y0, win.x1, win.y1
    if rows.size and (rows[0] < y0 or rows[-1] >= y1):
        inside = np.flatnonzero((rows >= y0) & (rows < y1))
        rows, w = rows.take(inside), w.take(inside, axis=0)
    nx, n = x1 - x0, len(rows)
    s0 = np.zeros(nx + n, dtype=np.uint32)
    m = np.zeros(nx + n, dtype=np.uint32)
    if n:
        w = w[:, x0:x1]
        _kernels.column_runs(w, rows.astype(np.uint32), s0[:nx], m[:nx])
        _kernels.column_runs(cv2.transpose(w), _indices(x0, x1), s0[nx:], m[nx:])
    return _window_result(s0, m, rows, height, win, config, frac_bits)


def process_windows(frame: np.ndarray, config: Config | None = None,
                    windows: Sequence[spec.Window] | None = None, *,
                    geometry: spec.Geometry | None = None,
                    background: np.ndarray | None = None) -> tuple[Positions, ...]:
    """The whole pipeline on one RGB888 frame, measured in ``windows``: one :class:`Positions` per window
    that is on, in window order (``None``: the whole frame, both axes).

    The blur and the weights are the frame's, computed once; each window then takes its own strongest
    segment, minimum weight and sentinel over the pixels inside it.  ``geometry`` is the build measured as
    (the position format, and which frames and minimum weights it takes); ``ConfigError`` when the frame or
    a window does not fit, or no window is on.  ``background`` (the laser-off frame, RGB888 of the same size)
    is what a background store does in ``SUBTRACT`` mode (:func:`background_intensity`).
    """
    config = config or Config()
    channel = _band_channel(config) if background is None else None
    if channel is not None:  # the intensity is one channel: take out only its band
        img = check_frame(frame)
    else:
        img, channel = background_intensity(frame, config, background), None
    height, width = img.shape[:2]
    frac_bits = _geometry(geometry, width, height, config).pos_frac_bits
    on = _windows(windows, width, height)
    if _kernels is not None and config.segment_mode is spec.SegmentMode.STRONGEST:
        rows, w = _lit_row_weights(img, config, channel)
        return tuple(_compiled_window_positions(rows, w, height, win, config, frac_bits) for win in on)
    rows, wt, lines = _lit_rows_weights(img, config, channel)
    return tuple(_window_positions(rows, wt, lines, height, win, config, frac_bits) for win in on)


def background_intensity(frame: np.ndarray, config: Config, background: np.ndarray | None) -> np.ndarray:
    """The intensity the blur sees: the frame's, less the background's (``None``: no background).

    The gateware's background store keeps the laser-off frame's *intensity* (8 bits a pixel, a third of
    RGB888's block RAM), so the subtraction comes after the channel weights, ``max(0, I(on) - I(off))``, both
    under this frame's weights (in a live stream the weights stay the same from the stored frame to this one).
    It differs from subtracting the pictures channel by channel
    (:func:`plazer.imageio.subtract_background`) only when more than one channel has weight.
    """
    img = intensity(frame, config.channel_weights)
    if background is None:
        return img
    off = intensity(background, config.channel_weights)
    if off.shape != img.shape:
        raise FrameError(f"background is {off.shape[1]}x{off.shape[0]} but the frame is "
                         f"{img.shape[1]}x{img.shape[0]}")
    return cv2.subtract(img, off)


def process(frame: np.ndarray, config: Config | None = None, *,
            geometry: spec.Geometry | None = None) -> Positions:
    """The whole pipeline on one RGB888 frame: every column's and every row's position."""
    (whole,) = process_windows(frame, config, geometry=geometry)
    return Positions(whole.columns, whole.rows, whole.frac_bits)


def stages(frame: np.ndarray, config: Config | None = None) -> dict[str, np.ndarray]:
    """Every intermediate array of :func:`process`, for pictures, debugging and per-stage gateware tests."""
    config = config or Config()
    img = intensity(frame, config.channel_weights)
    v = blur_vertical(img, config.kernel, config.shift)
    b = blur_horizontal(v, config.kernel, config.shift)
    w = weight(b, config.threshold, config.weight_mode)
    return {"intensity": img, "vertical": v, "blurred": b, "weight": w}


# ----------------------------------------------------------------------------------------------------------------
# Plain transcription of the spec, for the tests


def process_windows_reference(frame: np.ndarray, config: Config | None = None,
                              windows: Sequence[spec.Window] | None = None, *,
                              geometry: spec.Geometry | None = None,
                              background: np.ndarray | None = None) -> tuple[Positions, ...]:
    """Obvious integer implementation of ``docs/fixed-point.md`` with windows (slow; tests only)."""
    config = config or Config()
    f = check_frame(frame).astype(np.int64)
    height, width = f.shape[:2]
    frac = _geometry(geometry, width, height, config).pos_frac_bits
    on = _windows(windows, width, height)
    wr, wg, wb = config.channel_weights

    def weighted(px: np.ndarray) -> np.ndarray:
        return np.minimum((wr * px[:, :, 0] + wg * px[:, :, 1] + wb * px[:, :, 2]) >> spec.INTENSITY_SHIFT, 255)

    img = weighted(f)
    if background is not None:
        img = np.maximum(img - weighted(check_frame(background).astype(np.int64)), 0)
    k = config.kernel
    h = len(k) // 2
    rnd = (1 << config.shift) >> 1
    v = np.zeros_like(img)
    for r in range(h, height - h):
        acc = sum(k[i] * img[r - h + i, :] for i in range(len(k)))
        v[r] = np.minimum((acc + rnd) >> config.shift, 255)
    b = np.zeros_like(img)
    for c in range(h, width - h):
        acc = sum(k[i] * v[:, c - h + i] for i in range(len(k)))
        b[:, c] = np.minimum((acc + rnd) >> config.shift, 255)
    b[: min(h, height)] = 0
    b[max(height - h, 0) :] = 0
    if config.weight_mode is spec.WeightMode.BINARY:
        w = (b >= config.threshold).astype(np.int64)
    else:
        w = np.maximum(b - config.threshold, 0)

    def line_position(line: np.ndarray) -> int:
        best = (0, 0)
        cur = (0, 0)
        total = (0, 0)
        for i, x in enumerate(line.tolist()):
            if x > 0:
                cur = (cur[0] + x, cur[1] + x * i)
                total = (total[0] + x, total[1] + x * i)
            else:
                cur = (0, 0)
            if cur[0] > best[0]:  # a run only grows, so tracking it as it grows keeps the first maximum
                best = cur
        s0, s1 = best if config.segment_mode is spec.SegmentMode.STRONGEST else total
        if s0 < max(1, config.min_weight):
            return spec.POS_NO_RETURN
        return ((s1 << frac) + (s0 >> 1)) // s0

    out = []
    for win in on:
        ww = np.zeros_like(w)  # outside the window every pixel weighs 0
        ww[win.y0 : win.y1, win.x0 : win.x1] = w[win.y0 : win.y1, win.x0 : win.x1]
        cols = [line_position(ww[:, c]) for c in range(win.x0, win.x1)] if win.has_cols else []
        rows = [line_position(ww[r, :]) for r in range(win.y0, win.y1)] if win.has_rows else []
        out.append(Positions(np.array(cols, dtype=np.uint16), np.array(rows, dtype=np.uint16), frac, win))
    return tuple(out)


def process_reference(frame: np.ndarray, config: Config | None = None, *,
                      geometry: spec.Geometry | None = None) -> Positions:
    """Obvious integer implementation of ``docs/fixed-point.md`` over the whole frame (slow; tests only)."""
    (whole,) = process_windows_reference(frame, config, geometry=geometry)
    return Positions(whole.columns, whole.rows, whole.frac_bits)
