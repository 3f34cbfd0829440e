"""Stream payloads and register layouts of the laser-line pipeline (the interface other gateware builds on).

Everything here is an :mod:`amaranth.lib.data` layout so the SoC, the testbenches and the pipeline name the
same fields.  Field widths come from :mod:`plazer.spec`; layouts that depend on elaboration parameters (taps,
maximum frame size) are classes taking those parameters, so two pipelines built alike share equal layouts.
"""

from __future__ import annotations

from amaranth.lib import data
from amaranth.lib import enum as hdl_enum

from plazer import spec

__all__ = [
    "PixelLayout",
    "ConfigLayout",
    "ChannelWeightsLayout",
    "ResultLayout",
    "ErrorLayout",
    "Axis",
    "width_bits",
    "height_bits",
    "INDEX_BITS",
]

#: Bits of a column index / width field for the largest frame (640 needs 10).
INDEX_BITS = max((spec.MAX_WIDTH - 1).bit_length(), (spec.MAX_HEIGHT - 1).bit_length())


def width_bits(max_width: int = spec.MAX_WIDTH) -> int:
    """Bits of a width register that can hold ``max_width`` itself."""
    return max(1, max_width.bit_length())


def height_bits(max_height: int = spec.MAX_HEIGHT) -> int:
    """Bits of a height register that can hold ``max_height`` itself."""
    return max(1, max_height.bit_length())


#: One RGB888 pixel with its framing: ``first`` marks the frame's first pixel (start-of-frame), ``last`` the
#: last pixel of every line (end-of-line).  The framer checks both against the configured width and height.
PixelLayout = data.StructLayout(
    {
        "r": spec.PIXEL_BITS,
        "g": spec.PIXEL_BITS,
        "b": spec.PIXEL_BITS,
        "first": 1,
        "last": 1,
    }
)

ChannelWeightsLayout = data.StructLayout(
    {"r": spec.CHANNEL_WEIGHT_BITS, "g": spec.CHANNEL_WEIGHT_BITS, "b": spec.CHANNEL_WEIGHT_BITS}
)


class ConfigLayout(data.StructLayout):
    """Run-time configuration, latched by the pipeline when a frame's first pixel is accepted.

    ``coef[d]`` is the kernel tap at distance ``d`` from the centre (``coef[0]`` = centre); the kernel is
    symmetric, so ``taps // 2 + 1`` values describe it.  A shorter kernel is run zero-padded
    (:meth:`plazer.model.Config.padded`).
    """

    def __init__(self, taps: int = spec.MAX_TAPS, max_width: int = spec.MAX_WIDTH, max_height: int = spec.MAX_HEIGHT):
        self.taps = taps
        super().__init__(
            {
                "width": width_bits(max_width),
                "height": height_bits(max_height),
                "threshold": spec.THRESHOLD_BITS,
                "min_weight": spec.MIN_WEIGHT_BITS,
                "weights": ChannelWeightsLayout,
                "coef": data.ArrayLayout(spec.COEF_BITS, taps // 2 + 1),
                "shift": spec.SHIFT_BITS,
                "weight_mode": spec.WeightMode,
                "segment_mode": spec.SegmentMode,
            }
        )


class Axis(hdl_enum.IntEnum, shape=1):
    """Values of :data:`ResultLayout`'s ``axis`` field (an enum shape, so waveforms show COLUMN/ROW)."""

    COLUMN = 0  # pos is the laser row in column ``index``
    ROW = 1  # pos is the laser column in row ``index``


#: One result: Q10.6 position (``spec.POS_NO_RETURN`` when unlit), which line it belongs to, and ``last`` on the
#: frame's final result (the last row).  A good frame gives ``width`` columns (index 0..width-1), then
#: ``height`` rows.
ResultLayout = data.StructLayout(
    {
        "pos": spec.POS_BITS,
        "axis": Axis,
        "index": INDEX_BITS,
        "last": 1,
    }
)

#: Sticky error flags; each stays set until ``clear_errors`` is pulsed.  Any of them drops the frame it occurred
#: in (no results) and the framer waits for the next start-of-frame.
#: The flags and their meanings are :data:`plazer.spec.FRAMING_ERRORS` (also the PIPE_ERRORS register's fields).
ErrorLayout = data.StructLayout(dict.fromkeys(spec.FRAMING_ERRORS, 1))
