"""Column centroid: per-column (S0, S1) accumulators in block RAM, with the strongest-segment mode."""

from __future__ import annotations

from amaranth.hdl import Module, ShapeLike, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..bram import BlockRAM
from ..layouts import height_bits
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

__all__ = ["ColumnCentroid"]


class ColumnCentroid(wiring.Component):
    """Per-column centroid sums over a raster stream (counterpart: :func:`plazer.model.centroid_sums` /
    :func:`plazer.model.strongest_segment_sums` with ``axis=0``).

    Every interior token reads its column's state from block RAM, adds ``(w, w * row)`` to the running run
    and writes it back; in strongest-segment mode a zero weight ends the run and the best run is kept.  The
    state is 84 bits per column (cur S0/S1, best S0/S1) in 5 DP16KD at 640 columns.  ``w * row`` is a
    shift-and-add product (no DSP).  On the last row each token also emits its column's final sums, then
    the stage emits the border columns itself (see :func:`finals_output`); the output is the divider's
    input stream, one column per clock, in column order.

    The same column must not come back within 5 clocks (read-modify-write distance); the pipeline
    guarantees it by stalling frames narrower than that.  Parameters: ``taps``, ``max_width``,
    ``max_height``, ``tag_shape``.  Latency :attr:`LATENCY` from a token to its final.
    """

    READ_LEVEL = 2  # the address is known early; data (level 5) is re-registered in fabric
    LATENCY = 10

    def __init__(
        self,
        taps: int = spec.MAX_TAPS,
        max_width: int = spec.MAX_WIDTH,
        max_height: int = spec.MAX_HEIGHT,
        tag_shape: ShapeLike = 1,
    ):
        self.taps, self.max_width, self.max_height = taps, max_width, max_height
        self.in_layout = centroid_in_layout(height_bits(max_height - 1), tag_shape)
        self.state = state_layout(spec.S0_COL_BITS, spec.S1_COL_BITS)
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(DivisionLayout(tag_shape), always_ready=True)),
                "config": In(centroid_config_layout(max_width, max_height)),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        p = self.i.payload
        valid = delay_line(m, self.i.valid, 8, "cc_valid")
        first = delay_line(m, p.first, 8, "cc_first")
        tok = delay_line(m, p, 8, "cc_tok")  # tok[k] = the token at level k
        latch = Latch(m, self.config, valid, first, "cc")
        wi, tree = adder_tree(m, lut_product_terms(tok[1].index, tok[1].weight), "cc_wi", spec.S1_COL_BITS)
        assert tree == 3
        wi5 = Signal.like(wi, name="cc_wi5")
        m.d.sync += wi5.eq(wi)

        m.submodules.state_ram = ram = BlockRAM(self.state.size, self.max_width, "cc_state")
        m.d.comb += ram.raddr.eq(tok[self.READ_LEVEL].line)
        # level 4: the block RAM's output register; level 5: a fabric copy, so the add/compare below does not
        # start with the block RAM's clock-to-out and a long route out of the RAM column
        old = Signal(self.state, name="cc_old")
        m.d.sync += old.eq(ram.rdata)

        t5 = tok[5]
        strongest = latch.at(5).segment_mode == spec.SegmentMode.STRONGEST
        nxt = update(old, t5.weight, wi5, strongest, t5.reset)
        new = Signal(self.state, name="cc_new")  # level 6
        m.d.sync += [getattr(new, k).eq(v) for k, v in nxt.items()]
        t6 = tok[6]
        m.d.comb += [ram.waddr.eq(t6.line), ram.wdata.eq(new), ram.we.eq(valid[6] & t6.interior)]

        # levels 7-8: compare, then select (pick_registered)
        f_s0, f_s1 = pick_registered(m, new, t6.interior, "cc")
        t8 = tok[8]
        f_valid = Signal(name="cc_f_valid")
        f_eof = Signal(name="cc_f_eof")
        m.d.comb += [f_valid.eq(valid[8] & t8.final), f_eof.eq(valid[8] & t8.eof)]
        finals_output(
            m, level_valid=f_valid, s0=f_s0, s1=f_s1, line=t8.line, eof_valid=f_eof, tag=t8.tag,
            cfg=latch.at(8), taps=self.taps, out=self.o, name="cc",
        )
        return m
