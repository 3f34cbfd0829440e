"""Divider: centroid sums -> Q10.6 position, one result per clock (``docs/fixed-point.md`` step 6)."""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Mux, ShapeLike, Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..layouts import INDEX_BITS
from ._common import delay, delay_line
from .stage import Stage

__all__ = ["Divider", "NUM_BITS", "DEN_BITS", "DivisionLayout", "QuotientLayout"]

NUM_BITS = max(spec.S1_COL_BITS, spec.S1_ROW_BITS) + spec.POS_FRAC_BITS  # S1 << 6 plus S0 >> 1: 32 bits
DEN_BITS = max(spec.S0_COL_BITS, spec.S0_ROW_BITS)  # 18


def DivisionLayout(tag_shape: ShapeLike = 1) -> data.StructLayout:  # noqa: N802 - layout factory
    """What the centroid stages hand the divider: ``num // den`` unless ``no_return``."""
    return data.StructLayout(
        {"num": NUM_BITS, "den": DEN_BITS, "no_return": 1, "index": INDEX_BITS, "tag": tag_shape}
    )


def QuotientLayout(tag_shape: ShapeLike = 0) -> data.StructLayout:  # noqa: N802 - layout factory
    """What the divider hands on: one line's position (``spec.POS_NO_RETURN`` when unlit) and its index."""
    return data.StructLayout({"pos": spec.POS_BITS, "index": INDEX_BITS, "tag": tag_shape})


class Divider(Stage):
    """Pipelined restoring divider: ``pos = num // den`` in 16 stages, or ``spec.POS_NO_RETURN``.

    The centroid stages form ``num = (S1 << 6) + (S0 >> 1)`` and ``den = S0``, so the quotient is the spec's
    round-half-up position.  A weighted mean of indices never exceeds the largest index (639), so the
    quotient always fits 16 bits (at most 40896) and each stage compares only ``den``'s width plus one bit:
    16 stages of a 19-bit subtractor, no DSP.  Ports: ``i`` (:func:`DivisionLayout`), ``o`` (pos, index,
    tag).  Latency 17 (one clock per quotient bit and the no-return select), one result per clock.
    """

    STAGES = spec.POS_BITS

    def __init__(self, tag_shape: ShapeLike = 0):
        self.in_layout = DivisionLayout(tag_shape)
        self.out_layout = QuotientLayout(tag_shape)
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(self.out_layout, always_ready=True)),
            },
            self.STAGES + 1,
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        n = self.STAGES
        valid = delay_line(m, self.i.valid, self.latency, "div_valid")
        den = delay_line(m, self.i.payload.den, n, "div_den")
        # The divider works only a few hundred clocks per frame: holding its registers while it is empty costs
        # one clock enable in hardware and saves most of its simulation time.
        active = Signal(name="div_active")
        m.d.comb += active.eq(Cat(*valid[: self.latency]).any())
        sync = []
        rems = Signal(data.ArrayLayout(NUM_BITS, n), name="div_rem")
        quots = Signal(data.ArrayLayout(n, n), name="div_q")
        rem = self.i.payload.num
        quot = Signal(0)
        for k, bit in enumerate(range(n - 1, -1, -1)):
            # invariant: rem < den << (bit + 1), so rem >> bit fits DEN_BITS + 1 bits
            hi = rem[bit : bit + DEN_BITS + 1]
            diff = hi - den[k]
            ge = ~diff[-1]
            nrem = rems[k]
            nq = quots[k][: k + 1]
            sync += [
                nrem.eq(Mux(ge, Cat(rem[:bit], diff[: DEN_BITS + 1]), rem)),
                nq.eq(Cat(ge, quot)),
            ]
            rem, quot = nrem, nq
        nr = delay(m, self.i.payload.no_return, n, "div_nr")
        pos = Signal(spec.POS_BITS, name="div_pos")
        sync.append(pos.eq(Mux(nr, spec.POS_NO_RETURN, quot)))
        with m.If(active):
            m.d.sync += sync
        m.d.comb += [
            self.o.valid.eq(valid[self.latency]),
            self.o.payload.pos.eq(pos),
            self.o.payload.index.eq(delay(m, self.i.payload.index, self.latency, "div_index")),
            self.o.payload.tag.eq(delay(m, self.i.payload.tag, self.latency, "div_tag")),
        ]
        return m
