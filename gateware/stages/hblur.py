"""Horizontal blur: a K-tap shift register and the symmetric FIR."""

from __future__ import annotations

from amaranth.hdl import Module, ShapeLike, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ._common import Latch, delay, delay_line
from ._fir import fir_latency, symmetric_fir
from .vblur import BlurConfigLayout

__all__ = ["HorizontalBlur"]


class HorizontalBlur(wiring.Component):
    """Horizontal pass of the separable blur (counterpart: :func:`plazer.model.blur_horizontal`).

    The shift register advances on valid tokens only, so for the token of column ``x`` the output is the
    horizontal pass at column ``x - h``; it is meaningful for ``x >= taps - 1`` (the pipeline's token flags
    mark which outputs lie inside the frame).  Parameters: ``taps``, ``tag_shape``.  Ports: ``i`` (value,
    first, tag), ``o`` (value, first, tag), ``config`` (coef, shift).  Latency :attr:`latency`; DSP:
    ``taps // 2 + 1``; FF: 8 x taps for the window.
    """

    def __init__(self, taps: int = spec.MAX_TAPS, tag_shape: ShapeLike = 1):
        assert taps % 2 == 1 and spec.MIN_TAPS <= taps <= spec.MAX_TAPS
        self.taps = taps
        self.latency = 1 + fir_latency(taps)
        self.in_layout = data.StructLayout({"value": spec.INTENSITY_BITS, "first": 1, "tag": tag_shape})
        self.out_layout = self.in_layout
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(self.out_layout, always_ready=True)),
                "config": In(BlurConfigLayout(taps)),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        lat = self.latency
        valid = delay_line(m, self.i.valid, lat, "hb_valid")
        first = delay_line(m, self.i.payload.first, lat, "hb_first")
        taps = Signal(data.ArrayLayout(spec.INTENSITY_BITS, self.taps), name="hb_taps")
        window = [taps[i] for i in range(self.taps)]
        with m.If(self.i.valid):
            m.d.sync += window[0].eq(self.i.payload.value)
            m.d.sync += [window[i].eq(window[i - 1]) for i in range(1, self.taps)]
        latch = Latch(m, self.config, valid, first, "hb")
        out = symmetric_fir(m, window, 1, latch, "hb", platform)
        m.d.comb += [
            self.o.valid.eq(valid[lat]),
            self.o.payload.value.eq(out),
            self.o.payload.first.eq(first[lat]),
            self.o.payload.tag.eq(delay(m, self.i.payload.tag, lat, "hb_tag")),
        ]
        return m
