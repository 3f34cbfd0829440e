"""ResultsBuffer: double-buffered store of the pipeline's results for a host (CPU, bus bridge) to read."""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from .bram import BlockRAM
from .layouts import Axis, ResultLayout, height_bits, width_bits

__all__ = ["ResultsBuffer"]


class ResultsBuffer(wiring.Component):
    """Consumes :class:`~plazer.gateware.pipeline.LaserLinePipeline`'s ``o`` into two banks of block RAM.

    While frame N+1's results arrive in the write bank, the host reads frame N from the other through
    ``col_addr -> col_data`` and ``row_addr -> row_data`` (:attr:`READ_LATENCY` clocks: the block RAMs read
    through their output register, :class:`~plazer.gateware.bram.BlockRAM`; on ECP5 the bare DP16KD
    clock-to-out alone, 5.8 ns, misses a 150 MHz cycle).  On the frame's ``last``
    beat the banks swap, ``done`` pulses for one clock and ``frame_count`` increments; ``columns`` / ``rows``
    then hold how many results of each kind the readable frame has.  ``i.ready`` is always high: the
    buffer never stalls the pipeline.  Resources: 3 DP16KD at 640x480 (2 for columns, 1 for rows), ~60 FF.
    """

    READ_LATENCY = BlockRAM.READ_LATENCY

    def __init__(self, max_width: int = spec.MAX_WIDTH, max_height: int = spec.MAX_HEIGHT):
        self.max_width, self.max_height = max_width, max_height
        self._cbits = max(1, (max_width - 1).bit_length())
        self._rbits = max(1, (max_height - 1).bit_length())
        super().__init__(
            {
                "i": In(stream.Signature(ResultLayout)),
                "col_addr": In(self._cbits),
                "col_data": Out(spec.POS_BITS),
                "row_addr": In(self._rbits),
                "row_data": Out(spec.POS_BITS),
                "columns": Out(width_bits(max_width)),
                "rows": Out(height_bits(max_height)),
                "done": Out(1),
                "frame_count": Out(32),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        cb, rb = self._cbits, self._rbits
        m.submodules.cols = cols = BlockRAM(spec.POS_BITS, 2 << cb, name="cols")
        m.submodules.rows = rows = BlockRAM(spec.POS_BITS, 2 << rb, name="rows")
        wbank = Signal()
        n_cols = Signal.like(self.columns)
        n_rows = Signal.like(self.rows)
        beat = self.i.payload
        take = self.i.valid
        m.d.comb += self.i.ready.eq(1)
        m.d.comb += [
            cols.waddr.eq(Cat(beat.index[:cb], wbank)),
            cols.wdata.eq(beat.pos),
            cols.we.eq(take & (beat.axis == Axis.COLUMN)),
            rows.waddr.eq(Cat(beat.index[:rb], wbank)),
            rows.wdata.eq(beat.pos),
            rows.we.eq(take & (beat.axis == Axis.ROW)),
            cols.raddr.eq(Cat(self.col_addr, ~wbank)),
            rows.raddr.eq(Cat(self.row_addr, ~wbank)),
            self.col_data.eq(cols.rdata),
            self.row_data.eq(rows.rdata),
        ]
        m.d.sync += self.done.eq(0)
        with m.If(take):
            with m.If(beat.axis == Axis.COLUMN):
                m.d.sync += n_cols.eq(beat.index + 1)
            with m.Else():
                m.d.sync += n_rows.eq(beat.index + 1)
            with m.If(beat.last):
                m.d.sync += [
                    wbank.eq(~wbank),
                    self.done.eq(1),
                    self.frame_count.eq(self.frame_count + 1),
                    self.columns.eq(n_cols),
                    self.rows.eq(beat.index + 1),
                ]
        return m
