"""Readout: one frame's results held in block RAM and sent on as one stream, window by window."""

from __future__ import annotations

import operator
from functools import reduce

from amaranth.hdl import Const, Module, Mux, Signal, Value
from amaranth.lib import data, fifo, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..bram import BlockRAM
from ..layouts import Axis, ResultLayout, WindowLayout
from .divider import QuotientLayout

__all__ = ["Readout"]


def _segment_layout(geometry: spec.Geometry, windows: int) -> data.StructLayout:
    """One run of results the read-out sends: a window's columns or its rows (``first`` .. ``first + rest``)."""
    return data.StructLayout({"first": geometry.index_bits, "rest": geometry.index_bits, "single": 1,
                              "axis": Axis, "window": range(windows)})


class Readout(wiring.Component):
    """The pipeline's end: the window units' results in, the frame's results out in the promised order.

    The centroid stages finish rows during the frame and columns at its end, so the order the stream
    promises needs the frame's results in one place: per window a column store and a row store in block
    RAM, written by ``cols[n]`` / ``rows[n]`` at their ``index`` (every column and row of the frame).
    ``commit`` (with the frame's ``windows``) says every result of the frame is in; the read-out then sends,
    for each window that is on, its columns ``x0..x1-1`` (if its axis has COLS) and its rows ``y0..y1-1``
    (if ROWS): one *segment* each, ``last`` on the frame's final result.  The segments are worked out at
    commit and queued in the order they are sent, so the next one is always the queue's head and a
    one-result segment is followed by the next without a bubble.  A :attr:`FIFO_DEPTH`-entry FIFO keeps
    the reads in flight (block RAM and store select) from losing a beat under backpressure on ``o``, and
    ``release`` pulses once the last result has been read (the framer holds the next frame's first pixel
    until then).  One frame is stored, not two: the double buffer a host reads from while the next frame
    runs is :class:`~plazer.gateware.results.ResultsBuffer`.
    """

    #: clocks from ``commit`` to the first result at ``o``: the send order, the queue's load, the
    #: start flag, the block RAM read, the store select's register, the FIFO
    START_LATENCY = 1 + 1 + 1 + BlockRAM.READ_LATENCY + 1 + 1
    #: one place per clock from a read's issue until its FIFO place is counted free again, so an always-ready
    #: ``o`` takes a result every clock
    FIFO_DEPTH = BlockRAM.READ_LATENCY + 4

    def __init__(self, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height, windows: int = spec.DEFAULT_WINDOWS):
        self.geometry = g = spec.Geometry(max_width, max_height)
        self.max_width, self.max_height, self.n_windows = max_width, max_height, windows
        self.result_layout = ResultLayout(max_width, max_height, windows)
        super().__init__(
            {
                "cols": In(stream.Signature(QuotientLayout(g), always_ready=True)).array(windows),
                "rows": In(stream.Signature(QuotientLayout(g), always_ready=True)).array(windows),
                "commit": In(1),
                "windows": In(data.ArrayLayout(WindowLayout(max_width, max_height), windows)),
                "o": Out(stream.Signature(self.result_layout)),
                "release": Out(1),
                "busy": Out(1),
            }
        )

    def _stores(self, m: Module) -> list[BlockRAM]:
        """Segment ``2n`` is window ``n``'s columns, ``2n + 1`` its rows; one store each."""
        stores = []
        for n in range(self.n_windows):
            for kind, port, depth in (("col", self.cols[n], self.max_width), ("row", self.rows[n], self.max_height)):
                mem = BlockRAM(spec.POS_BITS, depth, f"{kind}_results{n}")
                m.submodules[f"{kind}_results{n}"] = mem
                bits = max(1, (depth - 1).bit_length())
                m.d.comb += [mem.waddr.eq(port.payload.index[:bits]), mem.wdata.eq(port.payload.pos),
                             mem.we.eq(port.valid)]
                stores.append(mem)
        return stores

    def elaborate(self, platform: object) -> Module:
        m = Module()
        nseg = 2 * self.n_windows
        stores = self._stores(m)
        seg_layout = _segment_layout(self.geometry, self.n_windows)

        # At commit: every segment's run and whether it is sent (the frame's windows are checked by the
        # framer, so an enabled segment is never empty).
        segs = Signal(data.ArrayLayout(seg_layout, nseg))
        todo = Signal(nseg)  # the segments the frame sends
        committed = Signal()  # a complete frame is stored and not yet read out
        release = Signal()
        # Each segment's length is worked out from the windows every clock, not at commit: the windows hold
        # the frame's values from its first pixel on, long before its commit, and the subtractor and its
        # zero test then stay out of the commit's path.
        rests = Signal(data.ArrayLayout(self.geometry.index_bits, nseg))
        singles = Signal(nseg)
        bounds = []
        for n in range(self.n_windows):
            w = self.windows[n]
            bounds += [(Axis.COLUMN, w.x0, w.x1, Value.cast(w.axis)[0]), (Axis.ROW, w.y0, w.y1, Value.cast(w.axis)[1])]
        for k, (_, lo, hi, _) in enumerate(bounds):
            m.d.sync += [rests[k].eq(hi - lo - 1), singles[k].eq(rests[k] == 0)]
        with m.If(self.commit):
            m.d.sync += committed.eq(1)
            for k, (axis, lo, _, on) in enumerate(bounds):
                s = segs[k]
                m.d.sync += [s.first.eq(lo), s.rest.eq(rests[k]), s.single.eq(singles[k]), s.axis.eq(axis),
                             s.window.eq(k // 2), todo[k].eq(on)]
        with m.Elif(release):
            m.d.sync += committed.eq(0)

        # From the registered ``todo``, every clock (it holds from commit to the next commit): which segment is
        # sent in each place of the frame's order (one-hot), and which place is the last.  The read-out loads
        # a queue in that order once, at commit + 2, and takes each next segment from the queue's head: no
        # select by a segment index sits in front of the next segment's choice (a priority encoder over
        # ``todo``, then a select by a register index, were the longest paths in turn).
        place = Signal(data.ArrayLayout(nseg, nseg))  # place[i][k]: segment k is the i-th sent
        last = Signal(nseg)  # last[i]: the i-th sent is the frame's last
        for k in range(nseg):
            rank = sum((todo[j] for j in range(k)), Const(0, 1))  # the segments sent before k
            m.d.sync += [place[i][k].eq(todo[k] & (rank == i)) for i in range(nseg)]
        count = sum((todo[j] for j in range(nseg)), Const(0, 1))
        m.d.sync += [last[i].eq(count == i + 1) for i in range(nseg)]
        warm = Signal()  # committed a clock ago: the order is in
        m.d.sync += warm.eq(committed)

        queue = Signal(data.ArrayLayout(seg_layout, nseg))  # the segments still to start, in order
        queue_last = Signal(nseg)
        queued = Signal()  # the queue holds this frame's segments and none has started
        # the queue moves a clock after a segment starts, so `begin` enables no more than the segment's own
        # registers; until it has moved, the next segment is its second place
        shift = Signal()

        # the segment being read: its axis and window (index runs from its first, remaining counts down)
        cur = Signal(data.StructLayout({"axis": Axis, "window": range(self.n_windows)}))
        idx = Signal(self.geometry.index_bits)
        remaining = Signal(self.geometry.index_bits)
        at_end = Signal()  # remaining == 0, kept as a flag
        final = Signal()  # cur is the frame's last segment
        started = Signal()  # `cur` holds this frame's first segment

        m.submodules.out_fifo = ofifo = fifo.SyncFIFO(width=self.result_layout.size, depth=self.FIFO_DEPTH)
        lat = BlockRAM.READ_LATENCY + 1  # the block RAM read and the store select's register
        rd_valid = Signal(lat)  # reads in flight
        rd_meta = Signal(data.ArrayLayout(self.result_layout, lat))
        rd_seg = Signal(data.ArrayLayout(range(nseg), lat))
        for mem in stores:
            m.d.comb += mem.raddr.eq(idx[: len(mem.raddr)])
        issue = Signal()
        begin = Signal()
        # FIFO places not yet promised to a read in flight: a counter, and whether one is left as a flag of
        # its own, so `issue` is one gate deep.  A place comes back a clock after it is read (``popped``): the
        # FIFO sits by the output pins, the counter by the stores.
        credits = Signal(range(ofifo.depth + 1), init=ofifo.depth)
        credit_ok = Signal(init=1)
        popped = Signal()
        m.d.sync += popped.eq(ofifo.r_en & ofifo.r_rdy)
        # none left next clock: none now and none back, or the last one issued now and none back
        m.d.sync += [credits.eq(credits - issue + popped),
                     credit_ok.eq(~(~popped & ((credits == 0) | ((credits == 1) & issue))))]
        m.d.comb += issue.eq(started & committed & credit_ok)

        with m.If(committed & warm & ~started & ~queued):
            for i in range(nseg):
                # one-hot: an OR of ANDs, no priority chain
                picked = [Value.cast(segs[k]) & place[i][k].replicate(seg_layout.size) for k in range(nseg)]
                m.d.sync += queue[i].eq(reduce(operator.or_, picked))
            m.d.sync += [queue_last.eq(last), queued.eq(1)]
        with m.Elif(shift):
            m.d.sync += [*(queue[i].eq(queue[i + 1]) for i in range(nseg - 1)), queue_last.eq(queue_last >> 1)]
        head = data.View(seg_layout, Mux(shift, queue[1], queue[0]))
        head_last = Mux(shift, queue_last[1], queue_last[0])
        m.d.sync += shift.eq(begin)
        with m.If(begin):
            m.d.sync += [cur.axis.eq(head.axis), cur.window.eq(head.window), idx.eq(head.first),
                         remaining.eq(head.rest), at_end.eq(head.single), final.eq(head_last)]
        with m.If(~started & queued):
            m.d.comb += begin.eq(1)
            m.d.sync += [started.eq(1), queued.eq(0)]
        m.d.sync += [rd_valid.eq(rd_valid << 1 | issue),
                     *(rd_meta[k].eq(rd_meta[k - 1]) for k in range(1, lat)),
                     *(rd_seg[k].eq(rd_seg[k - 1]) for k in range(1, lat))]
        with m.If(issue):
            m.d.sync += [
                rd_meta[0].axis.eq(cur.axis),
                rd_meta[0].window.eq(cur.window),
                rd_meta[0].index.eq(idx),
                rd_meta[0].last.eq(at_end & final),
                rd_seg[0].eq(cur.window * 2 + Value.cast(cur.axis)),
            ]
            with m.If(at_end):
                with m.If(final):
                    m.d.comb += release.eq(1)
                    m.d.sync += started.eq(0)
                with m.Else():
                    m.d.comb += begin.eq(1)
            with m.Else():
                m.d.sync += [idx.eq(idx + 1), remaining.eq(remaining - 1), at_end.eq(remaining == 1)]
        # registered: the framer's flow control must not wait on the read-out's decision
        m.d.sync += self.release.eq(release)
        # the store select in a clock of its own: the block RAMs' outputs are spread over the chip
        data_r = Signal(spec.POS_BITS)
        data_of = stores[0].rdata
        for k in range(1, nseg):
            data_of = Mux(rd_seg[lat - 2] == k, stores[k].rdata, data_of)
        m.d.sync += data_r.eq(data_of)
        out_word = Signal(self.result_layout)
        m.d.comb += [
            out_word.eq(rd_meta[lat - 1]),
            out_word.pos.eq(data_r),
            ofifo.w_en.eq(rd_valid[-1]),
            ofifo.w_data.eq(out_word),
            self.o.valid.eq(ofifo.r_rdy),
            self.o.payload.eq(ofifo.r_data),
            ofifo.r_en.eq(self.o.ready),
            self.busy.eq(committed | ofifo.r_rdy | rd_valid.any()),
        ]
        return m
