"""Column centroid: per-column (S0, S1) accumulators in block RAM."""

from __future__ import annotations

from collections.abc import Callable

from amaranth.hdl import Cat, Module, Mux, ShapeLike, Signal, Value
from amaranth.lib import data

from plazer import spec

from ..bram import BlockRAM
from ..layouts import Axis
from ._centroid import Centroid, restart_flag, update
from ._common import at_least_registered

__all__ = ["ColumnCentroid"]


class ColumnCentroid(Centroid):
    """Per-column centroid sums over a raster stream (``axis=0`` of the model's sums).

    Every interior token reads its column's state from block RAM, updates it and writes it back: 85 bits per
    column (cur S0/S1, best S0/S1, the run compare) in 5 DP16KD at 640 columns.  The same column must not
    come back within 7 clocks (read-modify-write distance, read at level 2, write at level 8); the pipeline
    guarantees it by stalling frames narrower than 8 pixels.
    Parameters: ``taps``, ``max_width``, ``max_height``, ``tag_shape``.
    """

    AXIS = Axis.COLUMN
    PREFIX = "cc"
    STATE_LEVEL = 6
    READ_LEVEL = 2  # the address is known early; data (level 5) is re-registered in fabric

    def __init__(self, taps: int = spec.MAX_TAPS, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height, tag_shape: ShapeLike = 0):
        super().__init__(taps, max_width, max_height, tag_shape)

    def accumulate(self, m: Module, sample: list[data.View], valid: list[Value], wi: Value,
                   strongest: Callable[[int], Value]) -> tuple[Value, Value]:
        wi5 = Signal.like(wi, name="cc_wi5")
        m.d.sync += wi5.eq(wi)
        # Each column's word holds its state and the run compare for it (``take``, see update()), worked out
        # when the word is written: compare, best-run select and its 44-bit fanout do not fit one 150 MHz
        # clock behind each other, and a compare straight on the read data starts with a long route out of
        # the RAM column.
        m.submodules.state_ram = ram = BlockRAM(self.state.size + 1, self.max_width, "cc_state")
        m.d.comb += ram.raddr.eq(sample[self.READ_LEVEL].line)
        # level 4: the block RAM's output register; level 5: a fabric copy, so the add below does not start
        # with that route either
        old = Signal(self.state, name="cc_old")
        take = Signal(name="cc_take")
        m.d.sync += [old.eq(ram.rdata[:-1]), take.eq(ram.rdata[-1])]
        s5 = sample[5]
        restart = restart_flag(m, sample[4], strongest(4), "cc")
        nxt = update(old, s5.weight, wi5, restart, s5.reset, take)
        new = Signal(self.state, name="cc_new")  # level 6
        # the same state again for the final pick, which sits apart from the write-back: a name yosys keeps
        # (see fanout()) rather than one register routed to both
        new_pick = Signal(self.state, name="cc_new_pick_fanout")
        m.d.sync += [getattr(reg, k).eq(v) for k, v in nxt.items() for reg in (new, new_pick)]
        # level 7: a copy of the new state for the compare alone; level 8: the word written back, state and
        # compare
        state7 = Signal(self.state, name="cc_state7")
        stored = Signal(self.state, name="cc_stored")
        # cur > best, its halves' compares registered and joined on the way into the block RAM
        stored_take = ~at_least_registered(m, state7.best_s0, state7.cur_s0, "cc_stored_take")
        m.d.sync += [state7.eq(new), stored.eq(state7)]
        s8 = sample[8]
        m.d.comb += [ram.waddr.eq(s8.line), ram.wdata.eq(Cat(stored, stored_take)),
                     ram.we.eq(valid[8] & s8.interior)]
        return new_pick, self._new_take(m, old, take, restart, sample)

    def _new_take(self, m: Module, old: Value, take: Value, restart: Value, sample: list[data.View]) -> Value:
        """``cur_s0 > best_s0`` of the new state (level 6) for the final pick, worked out beside the update
        rather than by a compare of the new sums: that compare, on a copy of the state placed by the pick's
        select, was the longest path of the stage.  With ``gap = best_s0 - cur_s0`` of the old state (a
        subtractor beside the update's adder), the run compare after a sample of weight ``w`` is: no after
        a restart, ``w != 0`` after a reset or when the current run led already, else ``w > gap``, an 8-bit
        compare once the gap's high bits are known to be zero."""
        n = len(old.cur_s0)
        gap = Signal(n, name="cc_gap")  # only read when cur_s0 <= best_s0, so it is never negative then
        led = Signal(name="cc_led")  # the old state's run compare, the restart flag and the reset, at level 6
        restart6 = Signal(name="cc_restart6")
        s5, s6 = sample[5], sample[6]
        m.d.sync += [gap.eq(old.best_s0 - old.cur_s0), led.eq(take | s5.reset), restart6.eq(restart)]
        w = s6.weight
        lo, hi = gap[: len(w)], gap[len(w):]
        fits = (hi == 0) if len(hi) else 1
        return ~restart6 & Mux(led, w != 0, fits & (lo < w))
