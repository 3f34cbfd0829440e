"""Divider: centroid sums -> fixed-point position, one result per clock (``docs/fixed-point.md`` step 6)."""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, ShapeLike, Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from plazer import spec

from ._common import delay, delay_line
from .stage import Stage

__all__ = ["Divider", "num_bits", "den_bits", "DivisionLayout", "QuotientLayout"]


def num_bits(geometry: spec.Geometry) -> int:
    """Width of ``(S1 << frac_bits) + (S0 >> 1)`` for the build's largest sums (32 bits at 640x480)."""
    return max(geometry.s1_col_bits, geometry.s1_row_bits) + geometry.pos_frac_bits + 1


def den_bits(geometry: spec.Geometry) -> int:
    """Width of ``S0`` for the build's largest sums (18 at 640x480)."""
    return max(geometry.s0_col_bits, geometry.s0_row_bits)


class DivisionLayout(data.StructLayout):
    """What the centroid stages hand the divider: ``num // den`` unless ``no_return``."""

    def __init__(self, geometry: spec.Geometry = spec.DEFAULT_GEOMETRY, tag_shape: ShapeLike = 1):
        super().__init__({"num": num_bits(geometry), "den": den_bits(geometry), "no_return": 1,
                          "index": geometry.index_bits, "tag": tag_shape})


class QuotientLayout(data.StructLayout):
    """What the divider hands on: one line's position (``spec.POS_NO_RETURN`` when unlit) and its index."""

    def __init__(self, geometry: spec.Geometry = spec.DEFAULT_GEOMETRY, tag_shape: ShapeLike = 0):
        super().__init__({"pos": spec.POS_BITS, "index": geometry.index_bits, "tag": tag_shape})


class Divider(Stage):
    """Pipelined non-restoring divider: ``pos = num // den`` in 16 stages, or ``spec.POS_NO_RETURN``.

    The centroid stages form ``num = (S1 << frac_bits) + (S0 >> 1)`` and ``den = S0``, so the quotient is
    the spec's round-half-up position.  A weighted mean of indices never exceeds the largest index
    (``max - 1``), so the quotient is at most ``(max - 1) << frac_bits``, which :class:`plazer.spec.Geometry`
    keeps below 2**16 for every build.  Stage ``k`` (quotient bit ``b = 15 - k``) adds ``den << b`` to the
    partial remainder when it is negative and subtracts it otherwise; the remainder then stays within
    ``-(den << b) .. (den << b) - 1``, so each stage works on ``den``'s width plus two bits, and its sign is
    the restoring divider's "it fits" test, i.e. the quotient bit.  Unlike a restoring divider, nothing
    follows the subtractor: the choice of add or subtract comes from the previous stage's sign flip-flop
    and sits in front of the carry chain, whose result goes straight into a register (a restoring stage's
    select after the carry chain, with its fanout over the remainder, was the build's longest path).
    Parameters: ``geometry`` (the build's, for the sum widths), ``tag_shape``.  Ports: ``i``
    (:class:`DivisionLayout`), ``o`` (:class:`QuotientLayout`).  Latency 17 (one clock per quotient bit and
    the no-return select), one result per clock; 16 adders one bit wider than a subtractor of the build's
    S0 + 1 bits, no DSP.
    """

    STAGES = spec.POS_BITS

    def __init__(self, geometry: spec.Geometry = spec.DEFAULT_GEOMETRY, tag_shape: ShapeLike = 0):
        self.geometry = geometry
        self.in_layout = DivisionLayout(geometry, tag_shape)
        self.out_layout = QuotientLayout(geometry, tag_shape)
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(self.out_layout, always_ready=True)),
            },
            self.STAGES + 1,
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        n, db = self.STAGES, den_bits(self.geometry)
        valid = delay_line(m, self.i.valid, self.latency, "div_valid")
        den = delay_line(m, self.i.payload.den, n, "div_den")
        # The divider works only a few thousand clocks per frame, so each stage loads only when the value at
        # its input is valid (its own bit of the valid delay line): in hardware one clock enable per stage
        # from a flip-flop, in simulation most of the divider's updates saved.
        # hi[k]: bits b.. of stage k's remainder (signed, den_bits + 2 wide), low[k]: the bits below b, which
        # no stage changes after reading them; neg[k]: its sign, one quotient bit (inverted) per stage
        his = Signal(data.ArrayLayout(db + 2, n), name="div_hi")
        lows = Signal(data.ArrayLayout(max(1, n - 1), n), name="div_low")
        negs = Signal(data.ArrayLayout(n, n), name="div_neg")
        num = self.i.payload.num
        # stage 0's remainder is num >= 0, below den << 16: its bits 15.. fit den_bits + 1 bits
        hi, low, neg, quot = num[n - 1 :], num[: n - 1], Const(0, 1), Const(0, 0)
        for k, bit in enumerate(range(n - 1, -1, -1)):
            # hi - den or hi + den as one carry chain: ``sub`` inverts den's bits, and a low bit below both
            # operands turns it into the chain's carry in
            sub = ~neg
            a_op = Cat(Const(1, 1), hi[: db + 2], Const(0, max(0, db + 2 - len(hi))))
            b_op = Cat(sub, den[k], Const(0, 2)) ^ Cat(Const(0, 1), sub.replicate(db + 2))
            total = (a_op + b_op)[1 : db + 3]
            with m.If(valid[k]):
                m.d.sync += [his[k].eq(total), negs[k][: k + 1].eq(Cat(total[-1], quot))]
                if bit:
                    m.d.sync += lows[k][:bit].eq(low)
            # the next stage's window is one bit lower; the top bit is only sign extension by then
            hi = Cat(lows[k][bit - 1], his[k][: db + 1]) if bit else his[k]
            low = lows[k][: bit - 1] if bit > 1 else Const(0, 0)
            neg, quot = his[k][-1], negs[k][: k + 1]
        quot = ~quot
        nr = delay(m, self.i.payload.no_return, n, "div_nr")
        pos = Signal(spec.POS_BITS, name="div_pos")
        with m.If(valid[n]):
            m.d.sync += pos.eq(Mux(nr, spec.POS_NO_RETURN, quot))
        m.d.comb += [
            self.o.valid.eq(valid[self.latency]),
            self.o.payload.pos.eq(pos),
            self.o.payload.index.eq(delay(m, self.i.payload.index, self.latency, "div_index")),
            self.o.payload.tag.eq(delay(m, self.i.payload.tag, self.latency, "div_tag")),
        ]
        return m
