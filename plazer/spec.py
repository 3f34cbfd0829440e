"""The one specification every part of PLazeR derives from.

The NumPy model (:mod:`plazer.model`), the gateware (:mod:`plazer.gateware`), the generated C header and the
docs all take their constants from here, so nothing that two parts must agree on is typed twice.  The exact
integer arithmetic these constants feed is written down in ``docs/fixed-point.md``; the model follows that
document to the bit and the gateware is tested bit-exact against the model.

Summary of the data path (all integer, no floating point anywhere on the device):

1. intensity  ``I = min(255, (wr*R + wg*G + wb*B) >> INTENSITY_SHIFT)``  (weights are 0..256)
2. vertical blur, then horizontal blur, each ``min(255, (sum_k c[k]*x[k] + round) >> shift)`` with one
   symmetric kernel of ``taps`` integer coefficients; ``round = (1 << shift) >> 1``
3. border rule ``BORDER_VALID_ONLY``: a blurred pixel exists only where the whole taps x taps window lies
   inside the frame; the ``(taps-1)/2`` pixel wide band along every edge is defined as intensity 0
4. weight: sub-pixel mode ``w = max(0, B - threshold)``; binary mode ``w = 1 if B >= threshold else 0``
5. per column (and per row): ``S0 = sum(w)``, ``S1 = sum(w * index)``; in strongest-segment mode only the
   contiguous run of ``w > 0`` with the largest ``S0`` counts (first one wins a tie)
6. position ``P = (S1 << frac_bits + (S0 >> 1)) // S0`` (round half up) in unsigned 16-bit fixed point, or
   ``POS_NO_RETURN`` when ``S0 < max(1, min_weight)``; ``frac_bits`` comes from the build's
   :class:`Geometry` (Q10.6 up to 1024 pixels, Q11.5 up to 2048, Q12.4 up to 4096)

Steps 4-6 run once per measurement :class:`Window`: a pixel outside a window's rectangle weighs 0 for it.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass

from amaranth.lib import enum as hdl_enum

from .errors import ConfigError

# --------------------------------------------------------------------------------------------------------------
# Version of this specification: bumped whenever a constant or a rule below changes, and exposed by the
# gateware's version register so host software can refuse a bitstream it does not understand.
SPEC_VERSION_MAJOR = 2
SPEC_VERSION_MINOR = 0

# --------------------------------------------------------------------------------------------------------------
# Frames.  The largest frame is a build parameter (:class:`Geometry`, below); this is the largest any build has.
MAX_FRAME = 4096
MIN_WIDTH = 1
MIN_HEIGHT = 1
PIXEL_BITS = 8  # per channel, RGB888 input
CHANNELS = 3
PIXEL_MAX = (1 << PIXEL_BITS) - 1

# --------------------------------------------------------------------------------------------------------------
# Intensity: a weighted sum of R, G, B. Weights are unsigned 0..256 so that (256, 0, 0) passes a channel
# through unchanged; the sum is clamped so out-of-range weight sets give a defined (saturated) result.
CHANNEL_WEIGHT_BITS = 9
CHANNEL_WEIGHT_MAX = 256
INTENSITY_SHIFT = 8
INTENSITY_BITS = 8
INTENSITY_MAX = (1 << INTENSITY_BITS) - 1
DEFAULT_CHANNEL_WEIGHTS = (256, 0, 0)  # red line laser: the red channel alone
LUMA_CHANNEL_WEIGHTS = (77, 150, 29)  # BT.601 luma, for white/green lasers or greyscale input

# --------------------------------------------------------------------------------------------------------------
# Gaussian kernel: one symmetric kernel used for both passes, odd number of taps.
MIN_TAPS = 3
MAX_TAPS = 15
DEFAULT_TAPS = 7
DEFAULT_SIGMA = 1.5
COEF_BITS = 12  # unsigned coefficient width; 9-bit pre-added pixel x 12-bit coefficient fits an 18x18 DSP
COEF_MAX = (1 << COEF_BITS) - 1
SHIFT_BITS = 4  # normalisation shift register width
SHIFT_MAX = (1 << SHIFT_BITS) - 1
DEFAULT_COEF_SHIFT = 10  # kernel_from_sigma makes coefficients that sum to 1 << 10
# kernel_from_sigma's shift range: below 6 the taps are too coarse to be a Gaussian, and 1 << 12 would not fit
# a 12-bit centre tap when sigma is small enough for the kernel to be an identity.
KERNEL_SHIFT_MIN = 6
KERNEL_SHIFT_MAX = COEF_BITS - 1


class Border(enum.Enum):
    """How the blur treats the frame edge.

    ``VALID_ONLY`` is the streaming-friendly rule: an output exists only where the window is complete, so the
    pipeline needs no flush cycles and no edge multiplexers, and total cycles stay pixels + a fixed latency.
    The price is a band of ``(taps-1)/2`` pixels along each edge where no line can be detected.
    """

    VALID_ONLY = "valid-only"


BORDER = Border.VALID_ONLY


def border_width(taps: int) -> int:
    """Pixels along each edge that the blur leaves dark (0) under :data:`BORDER`."""
    return (taps - 1) // 2


class Rounding(enum.Enum):
    """Rounding rule of every integer division/shift on the data path."""

    HALF_UP = "half-up"  # (x + d/2) // d, i.e. ties go away from zero for the non-negative values we have


ROUNDING = Rounding.HALF_UP

# --------------------------------------------------------------------------------------------------------------
# Weight stage
THRESHOLD_BITS = 8
THRESHOLD_MAX = (1 << THRESHOLD_BITS) - 1
DEFAULT_THRESHOLD = 64


# The mode enumerations are Amaranth enumerations with a fixed shape: the register map, the pipeline's
# configuration layout and the NumPy model all use the same class, so a waveform shows ``BINARY`` where it
# would show ``1``, and the members are still plain ints for the model, JSON and C.
class WeightMode(hdl_enum.IntEnum, shape=1):
    """Per-pixel weight fed to the centroid; the value is what the control register's field holds."""

    SUBPIXEL = 0  # w = max(0, B - threshold): intensity-weighted centroid, sub-pixel precise
    BINARY = 1  # w = 1 if B >= threshold: the original design's black & white average


class SegmentMode(hdl_enum.IntEnum, shape=1):
    """Which lit pixels of a column/row count towards its centroid."""

    ALL = 0  # every pixel with w > 0
    STRONGEST = 1  # only the contiguous run of w > 0 with the largest sum of w (first wins a tie)



class BackgroundMode(hdl_enum.IntEnum, shape=2):
    """What a pipeline built with a background store does with a frame's intensity (per frame).

    With a line laser lit on every other frame, the laser-off frame is the scene without the line: kept, and
    subtracted from the next laser-on frame, it leaves only what the laser added, so ambient light, lamps and
    bright surfaces no longer pass the threshold.
    """

    OFF = 0  # the intensity passes unchanged
    STORE = 1  # the intensity is kept as the background (and passes unchanged)
    SUBTRACT = 2  # max(0, intensity - background), the background kept from the last STORE frame


class LaserMode(hdl_enum.IntEnum, shape=2):
    """What the laser strobe does, switched only at VSYNC (so every frame is lit the same throughout)."""

    OFF = 0
    ON = 1
    ALTERNATE = 2  # lit on one frame, off on the next: each unlit frame is the background of the lit one after


class SCCBOp(hdl_enum.IntEnum, shape=1):
    """What one access on the sensor's configuration bus (SCCB) does."""

    WRITE = 0
    READ = 1


class FrameSource(hdl_enum.IntEnum, shape=1):
    """Where the SoC's pipeline takes its frames from."""

    HOST = 0  # frames the host pushes into the PIXEL port (START, pixel words, DONE)
    CAMERA = 1  # every frame the camera input delivers, without START


#: The largest frame (pixels) a background store holds: 640x480 intensities are 2.4 Mbit, 150 of the
#: LFE5U-85F's 208 block RAMs by size (the store built from 16384x1 banks takes 152); anything larger needs
#: external memory.
BACKGROUND_MAX_PIXELS = 640 * 480

# --------------------------------------------------------------------------------------------------------------
# Framing errors the pipeline flags, in bit order.  Each is sticky until cleared and drops the frame it occurred
# in (no results); the framer then waits for the next start-of-frame.  The gateware's ErrorLayout and the
# PIPE_ERRORS register's fields are both made from this table.
FRAMING_ERRORS = {
    "short_line": "End-of-line before FRAME_WIDTH pixels.",
    "long_line": "No end-of-line on the line's FRAME_WIDTH-th pixel.",
    "no_sof": "A pixel arrived while no frame was open (after reset or clear) without start-of-frame.",
    "extra_line": "Pixels after a complete frame without a new start-of-frame (more lines than the height).",
    "sof_mid_frame": "A start-of-frame inside an open frame (that frame is dropped, the new one starts).",
    "bad_config": "Start-of-frame with width or height outside 1..max: the frame is dropped.",
}

WEIGHT_MAX = INTENSITY_MAX  # largest per-pixel weight (sub-pixel mode with threshold 0)

# --------------------------------------------------------------------------------------------------------------
# Centroid sums: their widths are the build's (:class:`Geometry`), the worst case of its largest frame.
DEFAULT_MIN_WEIGHT = 32

# --------------------------------------------------------------------------------------------------------------
# Positions: unsigned fixed point in 16 bits, pixel centres at integer coordinates (row 0 = 0.0); the split
# between integer and fraction bits is the build's (:attr:`Geometry.pos_frac_bits`, 6 for the default build).
POS_BITS = 16
POS_NO_RETURN = (1 << POS_BITS) - 1  # 0xFFFF: fewer than min_weight lit (weight) in that column/row


def pos_to_float(pos: int, frac_bits: int) -> float:
    """Turn one position into pixels (NaN for the sentinel); vectorised form lives in the model."""
    return float("nan") if pos == POS_NO_RETURN else pos / (1 << frac_bits)


# --------------------------------------------------------------------------------------------------------------
# Frame geometry: the build parameter everything sized by the frame derives from.


@dataclass(frozen=True)
class Geometry:
    """The largest frame a build takes, and every width that follows from it.

    A build is elaborated for one geometry; run-time frames may be anything from 1x1 up to it, portrait or
    landscape.  Positions stay 16 bits: the integer part must hold the largest index of either axis, so the
    fraction gets what is left (Q10.6 up to 1024 pixels, Q11.5 up to 2048, Q12.4 up to 4096).  At least 10
    integer bits are kept so that every build up to 1024 (the spec-1 640x480 one included) has spec 1's
    Q10.6 positions bit for bit.  The largest position, ``(max - 1) << frac_bits``, stays below the sentinel.
    The sums are sized for the worst frame of the build (every pixel at :data:`WEIGHT_MAX`), so no
    accumulator can overflow.
    """

    max_width: int = 640
    max_height: int = 480

    def __post_init__(self) -> None:
        for name in ("max_width", "max_height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_FRAME):
                raise ValueError(f"{name} must be an integer in 1..{MAX_FRAME} (MAX_FRAME), got {v!r}")
        # the sentinel never collides: the largest position is (max - 1) << frac_bits
        assert (max(self.max_width, self.max_height) - 1) * self.pos_scale < POS_NO_RETURN

    @property
    def pos_int_bits(self) -> int:
        return max(10, (max(self.max_width, self.max_height) - 1).bit_length())

    @property
    def pos_frac_bits(self) -> int:
        return POS_BITS - self.pos_int_bits

    @property
    def pos_scale(self) -> int:
        """Position units per pixel (``1 << pos_frac_bits``)."""
        return 1 << self.pos_frac_bits

    @property
    def index_bits(self) -> int:
        """Bits of a column or row index (0..max-1) of either axis."""
        return max(1, (self.max_width - 1).bit_length(), (self.max_height - 1).bit_length())

    @property
    def s0_col_bits(self) -> int:
        """A column's weight sum over ``max_height`` pixels."""
        return (WEIGHT_MAX * self.max_height).bit_length()

    @property
    def s1_col_bits(self) -> int:
        return max(1, (WEIGHT_MAX * sum(range(self.max_height))).bit_length())

    @property
    def s0_row_bits(self) -> int:
        """A row's weight sum over ``max_width`` pixels."""
        return (WEIGHT_MAX * self.max_width).bit_length()

    @property
    def s1_row_bits(self) -> int:
        return max(1, (WEIGHT_MAX * sum(range(self.max_width))).bit_length())

    @property
    def min_weight_bits(self) -> int:
        """The minimum-weight field can demand any total the build can reach."""
        return max(self.s0_col_bits, self.s0_row_bits)

    def fits(self, width: int, height: int) -> bool:
        """Whether a ``width`` x ``height`` frame runs on this build."""
        return MIN_WIDTH <= width <= self.max_width and MIN_HEIGHT <= height <= self.max_height

    def check(self, width: int, height: int) -> None:
        """Raise :class:`~plazer.errors.ConfigError` naming both sizes unless the frame fits."""
        if not self.fits(width, height):
            raise ConfigError(
                f"a {width}x{height} frame does not fit a build for {self.max_width}x{self.max_height} "
                f"(width x height, each from 1)"
            )

    def __str__(self) -> str:
        return f"{self.max_width}x{self.max_height}"


DEFAULT_GEOMETRY = Geometry(640, 480)
#: the build with the widest fields: what a value must fit before any build is known
LARGEST_GEOMETRY = Geometry(MAX_FRAME, MAX_FRAME)


def geometry_for(width: int, height: int) -> Geometry:
    """The geometry the host model uses for a frame when no build is named.

    The default build's when the frame fits it (so a 640x480-or-smaller frame gets the same positions from
    the model as from the default bitstream), else the smallest that holds the frame.
    """
    if DEFAULT_GEOMETRY.fits(width, height):
        return DEFAULT_GEOMETRY
    return Geometry(width, height)


# --------------------------------------------------------------------------------------------------------------
# Measurement windows: run-time rectangles, each with its own results (a laser per window on the host).

DEFAULT_WINDOWS = 2  # window units in a build unless it says otherwise
MAX_WINDOWS = 4


class WindowAxis(hdl_enum.IntEnum, shape=2):
    """Which results a window gives; bit 0 = columns, bit 1 = rows (the register field's value).

    COLS suits a horizontal laser line (one position per column of the window), ROWS a vertical one.
    """

    OFF = 0
    COLS = 1
    ROWS = 2
    BOTH = 3


_WINDOW_TEXT = re.compile(r"^\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*:\s*(cols|rows|both)\s*$")


@dataclass(frozen=True)
class Window:
    """A half-open rectangle ``[x0, x1) x [y0, y1)`` of frame pixels and the results it gives.

    A pixel outside the rectangle weighs 0 for this window; the blur and its border band are still the
    frame's, so a window never changes the weights inside it, only which pixels count.  Positions are in
    frame coordinates.
    """

    x0: int
    y0: int
    x1: int
    y1: int
    axis: WindowAxis = WindowAxis.BOTH

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "axis", WindowAxis(self.axis))
        except ValueError:
            raise ConfigError(f"window axis must be one of {[a.name for a in WindowAxis]}, got {self.axis!r}") from None
        for name in ("x0", "y0", "x1", "y1"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool):
                raise ConfigError(f"window {name} must be an integer, got {v!r}")
            object.__setattr__(self, name, int(v))

    @classmethod
    def full(cls, width: int, height: int, axis: WindowAxis = WindowAxis.BOTH) -> Window:
        """The whole frame (the run-time default of window 0)."""
        return cls(0, 0, width, height, axis)

    @classmethod
    def parse(cls, text: str) -> Window:
        """``"X0,Y0,X1,Y1:cols|rows|both"`` (the command line's syntax)."""
        mt = _WINDOW_TEXT.match(text) if isinstance(text, str) else None
        if mt is None:
            raise ConfigError(f"window must be X0,Y0,X1,Y1:cols|rows|both (e.g. 0,0,640,240:cols), got {text!r}")
        x0, y0, x1, y1 = (int(v) for v in mt.groups()[:4])
        return cls(x0, y0, x1, y1, WindowAxis[mt.group(5).upper()])

    @property
    def on(self) -> bool:
        return self.axis != WindowAxis.OFF

    @property
    def has_cols(self) -> bool:
        return bool(self.axis & WindowAxis.COLS)

    @property
    def has_rows(self) -> bool:
        return bool(self.axis & WindowAxis.ROWS)

    def check(self, width: int, height: int) -> None:
        """Raise :class:`~plazer.errors.ConfigError` unless the rectangle is non-empty and inside the frame."""
        if not (0 <= self.x0 < self.x1 <= width and 0 <= self.y0 < self.y1 <= height):
            raise ConfigError(
                f"window {self} must satisfy 0 <= x0 < x1 <= {width} and 0 <= y0 < y1 <= {height} "
                f"(a {width}x{height} frame)"
            )

    def __str__(self) -> str:
        return f"{self.x0},{self.y0},{self.x1},{self.y1}:{self.axis.name.lower()}"
