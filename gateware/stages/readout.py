"""Readout: one frame's results held in block RAM and sent on as one stream, columns then rows."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal
from amaranth.lib import data, fifo, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..bram import BlockRAM
from ..layouts import INDEX_BITS, Axis, ResultLayout, height_bits, width_bits
from .divider import QuotientLayout

__all__ = ["Readout"]


class Readout(wiring.Component):
    """The pipeline's end: the dividers' results in, the frame's ``width`` columns then ``height`` rows out.

    The centroid stages finish rows during the frame and columns at its end, so the order the stream
    promises needs the frame's results in one place: a column store and a row store in block RAM, written
    by ``cols`` / ``rows`` at their ``index``.  ``commit`` (with the frame's ``width`` / ``height``) says
    every result of the frame is in; the store is then read out through a 4-entry FIFO, so the block RAM's
    read latency never loses a beat under backpressure on ``o``, and ``release`` pulses once the last row
    has been read (the framer holds the next frame's first pixel until then).  One frame is stored, not
    two: the double buffer a host reads from while the next frame runs is
    :class:`~plazer.gateware.results.ResultsBuffer`, downstream of the pipeline.
    """

    def __init__(self, max_width: int = spec.MAX_WIDTH, max_height: int = spec.MAX_HEIGHT):
        self.max_width, self.max_height = max_width, max_height
        super().__init__(
            {
                "cols": In(stream.Signature(QuotientLayout(), always_ready=True)),
                "rows": In(stream.Signature(QuotientLayout(), always_ready=True)),
                "commit": In(1),
                "width": In(width_bits(max_width)),
                "height": In(height_bits(max_height)),
                "o": Out(stream.Signature(ResultLayout)),
                "release": Out(1),
                "busy": Out(1),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        cbits = max(1, (self.max_width - 1).bit_length())
        rbits = max(1, (self.max_height - 1).bit_length())
        m.submodules.col_results = col_mem = BlockRAM(spec.POS_BITS, self.max_width, "col_results")
        m.submodules.row_results = row_mem = BlockRAM(spec.POS_BITS, self.max_height, "row_results")
        for mem, w, bits in ((col_mem, self.cols, cbits), (row_mem, self.rows, rbits)):
            m.d.comb += [mem.waddr.eq(w.payload.index[:bits]), mem.wdata.eq(w.payload.pos), mem.we.eq(w.valid)]

        # stored minus one: the read-out compares its index against them every clock
        last_col = Signal(width_bits(self.max_width))
        last_row = Signal(height_bits(self.max_height))
        committed = Signal()  # a complete frame is stored and not yet read out
        release = Signal()
        with m.If(self.commit):
            m.d.sync += [committed.eq(1), last_col.eq(self.width - 1), last_row.eq(self.height - 1)]
        with m.Elif(release):
            m.d.sync += committed.eq(0)

        phase = Signal()  # 0: columns, 1: rows
        idx = Signal(INDEX_BITS)
        m.submodules.out_fifo = ofifo = fifo.SyncFIFO(width=ResultLayout.size, depth=4)
        rd_valid = Signal(BlockRAM.READ_LATENCY)  # reads in flight
        rd_meta = Signal(data.ArrayLayout(ResultLayout, BlockRAM.READ_LATENCY))
        m.d.comb += [col_mem.raddr.eq(idx[:cbits]), row_mem.raddr.eq(idx[:rbits])]
        issue = Signal()
        end_of_phase = Signal()
        # FIFO places not yet promised to a read in flight: a counter, so `issue` is two gates deep.
        credits = Signal(range(ofifo.depth + 1), init=ofifo.depth)
        # beats left in this phase after the current one: a zero test instead of an index compare
        remaining = Signal(INDEX_BITS)
        started = Signal()  # `remaining` holds this frame's column count
        m.d.sync += credits.eq(credits - issue + (ofifo.r_en & ofifo.r_rdy))
        m.d.comb += [issue.eq(started & committed & (credits != 0)), end_of_phase.eq(remaining == 0)]
        with m.If(~started & committed):
            m.d.sync += [started.eq(1), remaining.eq(last_col)]
        m.d.sync += [rd_valid.eq(rd_valid << 1 | issue), rd_meta[1].eq(rd_meta[0])]
        with m.If(issue):
            m.d.sync += [
                rd_meta[0].axis.eq(Mux(phase, Axis.ROW, Axis.COLUMN)),
                rd_meta[0].index.eq(idx),
                rd_meta[0].last.eq(phase & end_of_phase),
            ]
            with m.If(end_of_phase):
                m.d.sync += [idx.eq(0), phase.eq(~phase), remaining.eq(last_row)]
                with m.If(phase):
                    m.d.comb += release.eq(1)
                    m.d.sync += started.eq(0)
            with m.Else():
                m.d.sync += [idx.eq(idx + 1), remaining.eq(remaining - 1)]
        # registered: the framer's flow control must not wait on the read-out's decision
        m.d.sync += self.release.eq(release)
        out_word = Signal(ResultLayout)
        meta = rd_meta[BlockRAM.READ_LATENCY - 1]
        m.d.comb += [
            out_word.eq(meta),
            out_word.pos.eq(Mux(meta.axis, row_mem.rdata, col_mem.rdata)),
            ofifo.w_en.eq(rd_valid[-1]),
            ofifo.w_data.eq(out_word),
            self.o.valid.eq(ofifo.r_rdy),
            self.o.payload.eq(ofifo.r_data),
            ofifo.r_en.eq(self.o.ready),
            self.busy.eq(committed | ofifo.r_rdy | rd_valid.any()),
        ]
        return m
