"""Weight stage: ``max(0, B - threshold)`` (sub-pixel mode) or ``B >= threshold`` (binary mode)."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, ShapeLike, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ._common import Latch, delay, delay_line

__all__ = ["Weight", "WeightConfigLayout"]

WeightConfigLayout = data.StructLayout({"threshold": spec.THRESHOLD_BITS, "weight_mode": 1})


class Weight(wiring.Component):
    """Per-pixel centroid weight (counterpart: :func:`plazer.model.weight`).

    Ports: ``i`` (value, first, tag), ``o`` (weight, first, tag), ``config`` (threshold, weight_mode) sampled
    when a token with ``first`` enters.  Latency :attr:`LATENCY`, no DSP, about 20 LUTs.
    """

    LATENCY = 3

    def __init__(self, tag_shape: ShapeLike = 1):
        self.in_layout = data.StructLayout({"value": spec.INTENSITY_BITS, "first": 1, "tag": tag_shape})
        self.out_layout = data.StructLayout({"weight": spec.INTENSITY_BITS, "first": 1, "tag": tag_shape})
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(self.out_layout, always_ready=True)),
                "config": In(WeightConfigLayout),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        lat = self.LATENCY
        valid = delay_line(m, self.i.valid, lat, "wt_valid")
        first = delay_line(m, self.i.payload.first, lat, "wt_first")
        b = Signal(spec.INTENSITY_BITS, name="wt_b")
        m.d.sync += b.eq(self.i.payload.value)
        latch = Latch(m, self.config, valid, first, "wt")
        # level 1 -> 2: one subtractor gives both modes (its sign is "below threshold");
        # level 2 -> 3: the mode select, kept apart so neither half holds a carry chain and a mux
        diff = Signal(spec.INTENSITY_BITS + 1, name="wt_diff")
        m.d.sync += diff.eq(b - latch.at(1).threshold)
        below = diff[-1]
        w = Signal(spec.INTENSITY_BITS, name="wt_w")
        m.d.sync += w.eq(
            Mux(latch.at(2).weight_mode == spec.WeightMode.BINARY, ~below, Mux(below, 0, diff[: spec.INTENSITY_BITS]))
        )
        m.d.comb += [
            self.o.valid.eq(valid[lat]),
            self.o.payload.weight.eq(w),
            self.o.payload.first.eq(first[lat]),
            self.o.payload.tag.eq(delay(m, self.i.payload.tag, lat, "wt_tag")),
        ]
        return m
