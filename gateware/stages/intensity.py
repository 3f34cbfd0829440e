"""Intensity stage: ``I = min(255, (wr*R + wg*G + wb*B) >> 8)`` with run-time channel weights."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Shape, ShapeLike, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..layouts import ChannelWeightsLayout
from ._common import Latch, adder_tree, delay, delay_line, lut_product_terms

__all__ = ["Intensity"]


class Intensity(wiring.Component):
    """Weighted sum of the three channels, shifted and clamped (counterpart: :func:`plazer.model.intensity`).

    Parameters: ``tag_shape``, a payload the stage carries along unchanged (the pipeline's token).

    Ports: ``i`` (r, g, b, first, tag), ``o`` (value, first, tag), ``weights`` sampled when a token with
    ``first`` enters.  Latency :attr:`LATENCY` clocks, one token per clock, no stalls (``valid`` travels along).
    Resources: no DSP: the three 8x9 products are 24 shift-and-add partial products in one adder tree.
    """

    def __init__(self, tag_shape: ShapeLike = 1):
        self.tag_shape = tag_shape
        self.in_layout = data.StructLayout(
            {"r": spec.PIXEL_BITS, "g": spec.PIXEL_BITS, "b": spec.PIXEL_BITS, "first": 1, "tag": tag_shape}
        )
        self.out_layout = data.StructLayout({"value": spec.INTENSITY_BITS, "first": 1, "tag": tag_shape})
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(self.out_layout, always_ready=True)),
                "weights": In(ChannelWeightsLayout),
            }
        )

    # 1 input register + ceil(log2(24)) tree levels + 1 shift/clamp register
    LATENCY = 1 + 5 + 1

    def elaborate(self, platform: object) -> Module:
        m = Module()
        lat = self.LATENCY
        valid = delay_line(m, self.i.valid, lat, "int_valid")
        first = delay_line(m, self.i.payload.first, lat, "int_first")
        px = Signal(self.in_layout, name="int_px")
        m.d.sync += px.eq(self.i.payload)
        w = Latch(m, self.weights, valid, first, "int").at(1)
        terms = (
            lut_product_terms(w.r, px.r) + lut_product_terms(w.g, px.g) + lut_product_terms(w.b, px.b)
        )
        bits = (3 * spec.CHANNEL_WEIGHT_MAX * spec.PIXEL_MAX).bit_length()
        total, tree = adder_tree(m, terms, "int_sum", bits)
        assert 1 + tree + 1 == lat, tree
        value = Signal(spec.INTENSITY_BITS, name="int_value")
        shifted = total[spec.INTENSITY_SHIFT :]
        m.d.sync += value.eq(Mux(shifted[spec.INTENSITY_BITS :].any(), spec.INTENSITY_MAX, shifted))
        m.d.comb += [
            self.o.valid.eq(valid[lat]),
            self.o.payload.value.eq(value),
            self.o.payload.first.eq(first[lat]),
            self.o.payload.tag.eq(delay(m, self.i.payload.tag, lat, "int_tag")),
        ]
        return m


_ = Shape  # re-exported type for annotations in callers
