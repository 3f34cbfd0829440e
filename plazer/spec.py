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
6. position ``P = (S1 << POS_FRAC_BITS + (S0 >> 1)) // S0`` (round half up) in unsigned Q10.6, or
   ``POS_NO_RETURN`` when ``S0 < max(1, min_weight)``
"""

from __future__ import annotations

import enum

from amaranth.lib import enum as hdl_enum

# --------------------------------------------------------------------------------------------------------------
# Version of this specification: bumped whenever a constant or a rule below changes, and exposed by the
# gateware's version register so host software can refuse a bitstream it does not understand.
SPEC_VERSION_MAJOR = 1
SPEC_VERSION_MINOR = 0

# --------------------------------------------------------------------------------------------------------------
# Frames
MAX_WIDTH = 640
MAX_HEIGHT = 480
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
# Centroid sums.  Widths are the worst case for the maximum frame, so no accumulator can overflow.
S0_COL_BITS = (WEIGHT_MAX * MAX_HEIGHT).bit_length()  # 17
S1_COL_BITS = (WEIGHT_MAX * sum(range(MAX_HEIGHT))).bit_length()  # 25
S0_ROW_BITS = (WEIGHT_MAX * MAX_WIDTH).bit_length()  # 18
S1_ROW_BITS = (WEIGHT_MAX * sum(range(MAX_WIDTH))).bit_length()  # 26
MIN_WEIGHT_BITS = max(S0_COL_BITS, S0_ROW_BITS)  # 18: can demand any achievable total
DEFAULT_MIN_WEIGHT = 32

# --------------------------------------------------------------------------------------------------------------
# Positions: unsigned fixed point Q10.6 in 16 bits, pixel centres at integer coordinates (row 0 = 0.0).
POS_BITS = 16
POS_FRAC_BITS = 6
POS_INT_BITS = POS_BITS - POS_FRAC_BITS
POS_SCALE = 1 << POS_FRAC_BITS
POS_NO_RETURN = (1 << POS_BITS) - 1  # 0xFFFF: fewer than min_weight lit (weight) in that column/row
assert (MAX_WIDTH - 1) * POS_SCALE < POS_NO_RETURN, "largest position must not collide with the sentinel"


def pos_to_float(pos: int) -> float:
    """Turn one Q10.6 position into pixels (NaN for the sentinel); vectorised form lives in the model."""
    return float("nan") if pos == POS_NO_RETURN else pos / POS_SCALE
