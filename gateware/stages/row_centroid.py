"""Row centroid: one (S0, S1) accumulator in registers, reset at each row's first interior pixel."""

from __future__ import annotations

from amaranth.hdl import Module, ShapeLike, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..layouts import width_bits
from ._centroid import (
    centroid_config_layout,
    centroid_in_layout,
    finals_output,
    pick_registered,
    state_layout,
    update,
)
from ._common import Latch, adder_tree, delay_line, lut_product_terms
from .divider import DivisionLayout

__all__ = ["RowCentroid"]


class RowCentroid(wiring.Component):
    """Per-row centroid sums (counterpart: :func:`plazer.model.centroid_sums` /
    :func:`plazer.model.strongest_segment_sums` with ``axis=1``).

    The row being streamed has one accumulator in registers (88 FF); ``w * column`` is shift-and-add.  A
    row's final sums leave on its last token; the last ``taps // 2`` rows (border band, their tokens would
    come after the frame) are emitted by the stage itself after the frame's last token.  Same ports as
    :class:`~plazer.gateware.stages.column_centroid.ColumnCentroid`; latency :attr:`LATENCY`.
    """

    LATENCY = 9

    def __init__(
        self,
        taps: int = spec.MAX_TAPS,
        max_width: int = spec.MAX_WIDTH,
        max_height: int = spec.MAX_HEIGHT,
        tag_shape: ShapeLike = 1,
    ):
        self.taps, self.max_width, self.max_height = taps, max_width, max_height
        self.in_layout = centroid_in_layout(width_bits(max_width - 1), tag_shape)
        self.state = state_layout(spec.S0_ROW_BITS, spec.S1_ROW_BITS)
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(DivisionLayout(tag_shape), always_ready=True)),
                "config": In(centroid_config_layout(max_height, max_width)),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        p = self.i.payload
        valid = delay_line(m, self.i.valid, 7, "rc_valid")
        first = delay_line(m, p.first, 7, "rc_first")
        tok = delay_line(m, p, 7, "rc_tok")
        latch = Latch(m, self.config, valid, first, "rc")
        wi, tree = adder_tree(m, lut_product_terms(tok[1].index, tok[1].weight), "rc_wi", spec.S1_ROW_BITS)
        assert tree == 3

        state = Signal(self.state, name="rc_state")  # after the level-4 token
        t4 = tok[4]
        strongest = latch.at(4).segment_mode == spec.SegmentMode.STRONGEST
        nxt = update(state, t4.weight, wi, strongest, t4.reset)
        with m.If(valid[4] & t4.interior):
            m.d.sync += [getattr(state, k).eq(v) for k, v in nxt.items()]

        # level 5: state holds the level-4 token's update; levels 6-7: compare, then select (pick_registered)
        f_s0, f_s1 = pick_registered(m, state, tok[5].interior, "rc")
        t7 = tok[7]
        f_valid = Signal(name="rc_f_valid")
        f_eof = Signal(name="rc_f_eof")
        m.d.comb += [f_valid.eq(valid[7] & t7.final), f_eof.eq(valid[7] & t7.eof)]
        finals_output(
            m, level_valid=f_valid, s0=f_s0, s1=f_s1, line=t7.line, eof_valid=f_eof, tag=t7.tag,
            cfg=latch.at(7), taps=self.taps, out=self.o, name="rc",
        )
        return m
