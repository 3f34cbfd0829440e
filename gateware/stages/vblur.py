"""Vertical blur: K-1 line buffers in block RAM, two 8-bit lines per RAM word, and the symmetric FIR."""

from __future__ import annotations

from amaranth.hdl import Cat, Module, ShapeLike
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..bram import BlockRAM
from ..layouts import width_bits
from ._common import Latch, delay, delay_line
from ._fir import fir_latency, symmetric_fir

__all__ = ["VerticalBlur", "BlurConfigLayout"]


def BlurConfigLayout(taps: int) -> data.StructLayout:  # noqa: N802 - a layout factory reads like a type
    """``coef[d]`` = tap at distance ``d`` from the centre, ``shift`` = normalisation shift."""
    return data.StructLayout({"coef": data.ArrayLayout(spec.COEF_BITS, taps // 2 + 1), "shift": spec.SHIFT_BITS})


class VerticalBlur(wiring.Component):
    """Vertical pass of the separable blur (counterpart: :func:`plazer.model.blur_vertical`).

    For the token of input pixel (row ``r``, column ``col``) the output is the vertical pass at row ``r - h``
    (``h = taps // 2``), column ``col``: the window is the K-1 buffered lines plus the incoming pixel.  The
    output is meaningful for ``r >= taps - 1`` only (earlier rows of the window are still the previous
    frame's); the pipeline's token flags say which outputs are inside the frame, which is the spec's
    valid-only border rule.

    Line buffers: each column's K-1 previous pixels are one RAM word, read, shifted by one line and written
    back (a read-modify-write per pixel).  The word is split into (K-1)/2 memories of 16 bits, i.e. two lines
    per 1024x18 DP16KD: 7 block RAMs at 15 taps and 640 columns.  The RAM output is registered once more in
    fabric, which keeps the block-RAM clock-to-out off the multiplier path.  The same column must not come
    back within 3 clocks (the pipeline guarantees it by stalling very narrow frames).

    Parameters: ``taps`` (odd 3..15), ``max_width``, ``tag_shape``.  Ports: ``i`` (value, col, first, tag),
    ``o`` (value, first, tag), ``config`` (coef, shift) sampled when a ``first`` token enters.
    Latency :attr:`latency`; DSP: ``taps // 2 + 1``.
    """

    RAM_LATENCY = BlockRAM.READ_LATENCY  # address register + the block RAM's output register

    def __init__(self, taps: int = spec.MAX_TAPS, max_width: int = spec.MAX_WIDTH, tag_shape: ShapeLike = 1):
        assert taps % 2 == 1 and spec.MIN_TAPS <= taps <= spec.MAX_TAPS
        self.taps, self.max_width = taps, max_width
        self.latency = self.RAM_LATENCY + fir_latency(taps)
        self.in_layout = data.StructLayout(
            {"value": spec.INTENSITY_BITS, "col": width_bits(max_width), "first": 1, "tag": tag_shape}
        )
        self.out_layout = data.StructLayout({"value": spec.INTENSITY_BITS, "first": 1, "tag": tag_shape})
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(self.out_layout, always_ready=True)),
                "config": In(BlurConfigLayout(taps)),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        k = self.taps
        lat = self.latency
        valid = delay_line(m, self.i.valid, lat, "vb_valid")
        first = delay_line(m, self.i.payload.first, lat, "vb_first")
        value = delay_line(m, self.i.payload.value, self.RAM_LATENCY, "vb_px")
        col = delay_line(m, self.i.payload.col, self.RAM_LATENCY, "vb_col")
        # One RAM word holds the column's K-1 previous pixels: in hardware it splits into (K-1)/2 DP16KD of
        # 1024x18, two lines each; for the simulator it is one memory instead of seven.
        nlines = k - 1
        m.submodules.line_ram = ram = BlockRAM(nlines * spec.INTENSITY_BITS, self.max_width, "vb_line")
        assert ram.READ_LATENCY == self.RAM_LATENCY
        q = ram.rdata  # level RAM_LATENCY: the block RAM's output register
        m.d.comb += ram.raddr.eq(self.i.payload.col)
        lines = [q[8 * j : 8 * j + 8] for j in range(nlines)]  # lines[j] = pixel j+1 rows above
        window_new = [value[self.RAM_LATENCY]] + lines  # window_new[i] = pixel i rows above the newest
        m.d.comb += [
            ram.waddr.eq(col[self.RAM_LATENCY]),
            ram.we.eq(valid[self.RAM_LATENCY]),
            ram.wdata.eq(Cat(*window_new[:nlines])),
        ]
        latch = Latch(m, self.config, valid, first, "vb")
        out = symmetric_fir(m, window_new, self.RAM_LATENCY, latch, "vb", platform)
        m.d.comb += [
            self.o.valid.eq(valid[lat]),
            self.o.payload.value.eq(out),
            self.o.payload.first.eq(first[lat]),
            self.o.payload.tag.eq(delay(m, self.i.payload.tag, lat, "vb_tag")),
        ]
        return m
