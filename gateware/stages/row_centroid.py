"""Row centroid: one (S0, S1) accumulator in registers, reset at each row's first interior pixel."""

from __future__ import annotations

from collections.abc import Callable

from amaranth.hdl import Module, Mux, ShapeLike, Signal, Value, signed
from amaranth.lib import data

from plazer import spec

from ..layouts import Axis
from ._centroid import Centroid, restart_flag, update
from ._common import fanout

__all__ = ["RowCentroid"]


class RowCentroid(Centroid):
    """Per-row centroid sums (``axis=1`` of the model's sums).

    Only the row being streamed needs an accumulator, so it lives in registers (88 FF at 640x480).  Parameters and
    ports as :class:`~plazer.gateware.stages.column_centroid.ColumnCentroid`.
    """

    AXIS = Axis.ROW
    PREFIX = "rc"
    STATE_LEVEL = 5

    def __init__(self, taps: int = spec.MAX_TAPS, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height, tag_shape: ShapeLike = 0):
        super().__init__(taps, max_width, max_height, tag_shape)

    def accumulate(self, m: Module, sample: list[data.View], valid: list[Value], wi: Value,
                   strongest: Callable[[int], Value]) -> tuple[Value, Value]:
        state = Signal(self.state, name="rc_state")  # after the level-4 sample: level 5
        # gap = best_s0 - cur_s0, kept beside the state so that update()'s run compare is its sign bit: the
        # row's pixels come one per clock, and a compare in series with the best-run select and its fanout
        # does not fit one 150 MHz clock.
        gap = Signal(signed(len(state.cur_s0) + 1), name="rc_gap")
        take = gap < 0
        s4 = sample[4]
        w = s4.weight
        restart = restart_flag(m, sample[3], strongest(3), "rc")
        nxt = update(state, w, wi, restart, s4.reset, take)
        # reset: best 0, cur w; restart: cur 0, best as update() picks it; else cur + w against that best.
        # Only the last select waits for the subtractor: the other cases are worked out beside it.
        grows = ~s4.reset & ~restart & ~take
        other = Mux(~s4.reset & restart, Mux(take, state.cur_s0, state.best_s0), -w)
        gap_next = Mux(grows, gap - w, other)
        # the state's enable from a flip-flop: `valid & interior` of the level-4 sample, a gate in front of
        # every state bit's enable, left too little of the clock for the route to them
        (load,) = fanout(m, valid[3] & sample[3].interior, 1, "rc_load")
        with m.If(load):
            m.d.sync += [*(getattr(state, k).eq(v) for k, v in nxt.items()), gap.eq(gap_next)]
        # the final pick's compare is the gap's sign too
        return state, take
