"""The laser-line pipeline: RGB888 pixels in, per-column and per-row Q10.6 positions out, one pixel per clock.

Stage chain (each a public component in :mod:`plazer.gateware.stages`)::

    Framer -> Intensity -> VerticalBlur -> HorizontalBlur -> Weight -+-> ColumnCentroid -> Divider -+-> banks
                                                                     +-> RowCentroid    -> Divider -+   |
                                                                                              read-out -> o

Every stage is a fixed-latency pipeline that advances each clock; the only flow control is at the two ends:
the framer's ``i.ready`` and the read-out FIFO feeding ``o``.  Results go to one of two banks (block RAM);
a bank is read out only once its frame has completed without error, so broken frames emit nothing and the
host-side consumer can take its time with frame N while frame N+1 streams in.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Signal
from amaranth.lib import data, fifo, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from .bram import BlockRAM
from .layouts import INDEX_BITS, Axis, ConfigLayout, ErrorLayout, PixelLayout, ResultLayout, height_bits, width_bits
from .stages._common import delay
from .stages._fir import fir_latency
from .stages.column_centroid import ColumnCentroid
from .stages.divider import Divider
from .stages.framer import Framer
from .stages.hblur import HorizontalBlur
from .stages.intensity import Intensity
from .stages.row_centroid import RowCentroid
from .stages.vblur import VerticalBlur
from .stages.weight import Weight

__all__ = ["LaserLinePipeline", "pipeline_timing"]


def _tag_layout(max_width: int, max_height: int) -> data.StructLayout:
    return data.StructLayout(
        {
            "col": width_bits(max_width),
            "row": height_bits(max_height),
            "interior": 1,
            "first_row": 1,
            "first_col": 1,
            "col_final": 1,
            "row_final": 1,
            "eof": 1,
            "bank": 1,
        }
    )


def pipeline_timing(taps: int) -> dict:
    """Fixed latencies (clocks) of a ``taps`` pipeline, without building it.

    ``front``: framer token to the centroid stages; ``commit``: a frame's last token until all its results
    are in the bank (centroid, divider, the ``taps // 2`` border lines emitted after the frame, the write);
    ``latency``: what a frame takes beyond one clock per pixel and one per result, i.e. with no stalls the
    last result leaves ``pixels + width + height + latency`` clocks after the first pixel is accepted
    (2 framer registers + commit + 1 read-out start + 2 block-RAM read + 1 FIFO).
    """
    fir = fir_latency(taps)
    front = Intensity.LATENCY + (BlockRAM.READ_LATENCY + fir) + (1 + fir) + Weight.LATENCY
    final = front + max(ColumnCentroid.LATENCY, RowCentroid.LATENCY) + Divider.LATENCY
    commit = final + taps // 2 + 2
    return {"front": front, "commit": commit, "latency": commit + 6}


class LaserLinePipeline(wiring.Component):
    """The whole streaming pipeline (counterpart: :func:`plazer.model.process`), bit-exact with the model.

    Parameters: ``taps`` (odd, 3..15; the device's kernel length: a shorter kernel runs zero-padded),
    ``max_width``, ``max_height`` (largest frame; run-time ``config.width/height`` may be anything from 1).

    Ports: ``i`` pixels (:data:`~plazer.gateware.layouts.PixelLayout`), ``config``
    (:class:`~plazer.gateware.layouts.ConfigLayout`, latched at each start-of-frame), ``o`` results
    (:data:`~plazer.gateware.layouts.ResultLayout`: ``width`` columns then ``height`` rows after each good
    frame), ``busy``, ``errors`` (sticky), ``clear_errors``, ``abort``.  See docs/gateware.md for the timing.
    """

    def __init__(
        self, *, taps: int = spec.MAX_TAPS, max_width: int = spec.MAX_WIDTH, max_height: int = spec.MAX_HEIGHT
    ):
        if not (isinstance(taps, int) and taps % 2 == 1 and spec.MIN_TAPS <= taps <= spec.MAX_TAPS):
            raise ValueError(f"taps must be odd and in {spec.MIN_TAPS}..{spec.MAX_TAPS}, got {taps!r}")
        if not (1 <= max_width <= spec.MAX_WIDTH and 1 <= max_height <= spec.MAX_HEIGHT):
            raise ValueError(f"max frame {max_width}x{max_height} exceeds {spec.MAX_WIDTH}x{spec.MAX_HEIGHT}")
        self.taps, self.max_width, self.max_height = taps, max_width, max_height
        tag = _tag_layout(max_width, max_height)
        self._tag = tag
        self.intensity = Intensity(tag)
        self.vblur = VerticalBlur(taps, max_width, tag)
        self.hblur = HorizontalBlur(taps, tag)
        self.weight = Weight(tag)
        self.col_centroid = ColumnCentroid(taps, max_width, max_height, 1)
        self.row_centroid = RowCentroid(taps, max_width, max_height, 1)
        self.col_divider = Divider(1)
        self.row_divider = Divider(1)
        t = pipeline_timing(taps)
        assert t["front"] == self.intensity.LATENCY + self.vblur.latency + self.hblur.latency + self.weight.LATENCY
        #: clocks from the framer's token to the centroid stages' inputs
        self.front_latency = t["front"]
        # Every stage has sampled the frame config once the start-of-frame token has entered the last one.
        self.holdoff = t["front"] + 2
        # A frame's results are all in its bank this long after its last token (tail of border lines + write).
        self.commit_delay = t["commit"]
        #: With no stalls, a frame's last result leaves ``pixels + width + height + latency`` clocks after its
        #: first pixel is accepted; the tests measure it.
        self.latency = t["latency"]
        self.framer = Framer(taps, max_width, max_height, holdoff=self.holdoff, min_line=8)
        super().__init__(
            {
                "i": In(stream.Signature(PixelLayout)),
                "config": In(ConfigLayout(taps, max_width, max_height)),
                "o": Out(stream.Signature(ResultLayout)),
                "busy": Out(1),
                "errors": Out(ErrorLayout),
                "clear_errors": In(1),
                "abort": In(1),
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        h = self.taps // 2
        fr, it, vb, hb, wt = self.framer, self.intensity, self.vblur, self.hblur, self.weight
        cc, rc, cd, rd = self.col_centroid, self.row_centroid, self.col_divider, self.row_divider
        for name in ("framer", "intensity", "vblur", "hblur", "weight", "col_centroid", "row_centroid",
                     "col_divider", "row_divider"):
            m.submodules[name] = getattr(self, name)

        wiring.connect(m, wiring.flipped(self.i), fr.i)
        m.d.comb += [
            fr.config.eq(self.config),
            fr.abort.eq(self.abort),
            fr.clear_errors.eq(self.clear_errors),
            self.errors.eq(fr.errors),
        ]
        fc = fr.frame_config

        # framer -> intensity: the token's position flags ride along as the tag
        t = fr.o.payload
        m.d.comb += [
            it.i.valid.eq(fr.o.valid),
            it.i.payload.r.eq(t.r),
            it.i.payload.g.eq(t.g),
            it.i.payload.b.eq(t.b),
            it.i.payload.first.eq(t.first),
            it.weights.eq(fc.weights),
        ]
        for f, _ in self._tag:
            m.d.comb += it.i.payload.tag[f].eq(t[f])
        m.d.comb += [
            vb.i.valid.eq(it.o.valid),
            vb.i.payload.value.eq(it.o.payload.value),
            vb.i.payload.col.eq(it.o.payload.tag.col),
            vb.i.payload.first.eq(it.o.payload.first),
            vb.i.payload.tag.eq(it.o.payload.tag),
            vb.config.coef.eq(fc.coef),
            vb.config.shift.eq(fc.shift),
            *_fwd(hb.i, vb.o),
            hb.config.coef.eq(fc.coef),
            hb.config.shift.eq(fc.shift),
            *_fwd(wt.i, hb.o),
            wt.config.threshold.eq(fc.threshold),
            wt.config.weight_mode.eq(fc.weight_mode),
        ]
        wp = wt.o.payload
        all_lit = (fc.weight_mode == spec.WeightMode.BINARY) & (fc.threshold == 0)
        for stage, line, index, reset, final, lines, length in (
            (cc, wp.tag.col - h, wp.tag.row - h, wp.tag.first_row, wp.tag.col_final, fc.width, fc.height),
            (rc, wp.tag.row - h, wp.tag.col - h, wp.tag.first_col, wp.tag.row_final, fc.height, fc.width),
        ):
            m.d.comb += [
                stage.i.valid.eq(wt.o.valid),
                stage.i.payload.weight.eq(wp.weight),
                stage.i.payload.index.eq(index),
                stage.i.payload.line.eq(line),
                stage.i.payload.interior.eq(wp.tag.interior),
                stage.i.payload.reset.eq(reset),
                stage.i.payload.final.eq(final),
                stage.i.payload.eof.eq(wp.tag.eof),
                stage.i.payload.first.eq(wp.first),
                stage.i.payload.tag.eq(wp.tag.bank),
                stage.config.segment_mode.eq(fc.segment_mode),
                stage.config.min_weight.eq(fc.min_weight),
                stage.config.all_lit.eq(all_lit),
                stage.config.lines.eq(lines),
                stage.config.length.eq(length),
            ]
        m.d.comb += [*_fwd(cd.i, cc.o), *_fwd(rd.i, rc.o)]

        # Result banks: {bank, index} addresses; two banks of columns and two of rows.
        cbits = max(1, (self.max_width - 1).bit_length())
        rbits = max(1, (self.max_height - 1).bit_length())
        m.submodules.col_results = col_mem = BlockRAM(spec.POS_BITS, 2 << cbits, "col_results")
        m.submodules.row_results = row_mem = BlockRAM(spec.POS_BITS, 2 << rbits, "row_results")
        for mem, div, bits in ((col_mem, cd, cbits), (row_mem, rd, rbits)):
            m.d.comb += [
                mem.waddr.eq(Cat(div.o.payload.index[:bits], div.o.payload.tag)),
                mem.wdata.eq(div.o.payload.pos),
                mem.we.eq(div.o.valid),
            ]

        # Per-bank frame size, recorded as the frame's last token leaves the framer.
        dims_w = [Signal(width_bits(self.max_width), name=f"bank{b}_width") for b in range(2)]
        dims_h = [Signal(height_bits(self.max_height), name=f"bank{b}_height") for b in range(2)]
        with m.If(fr.o.valid & t.eof):
            for b in range(2):
                with m.If(t.bank == b):
                    # stored minus one: the read-out compares its index against them every clock
                    m.d.sync += [dims_w[b].eq(fc.width - 1), dims_h[b].eq(fc.height - 1)]

        # Commit: a fixed delay after the frame's last token every result of that frame is in its bank.
        commit = delay(m, fr.o.valid & t.eof, self.commit_delay, "commit")

        # Read-out: committed banks in order (they alternate), columns then rows, through a small FIFO so
        # the 1-clock RAM read latency never loses a beat under backpressure.
        committed = Signal(2)
        sbank = Signal()
        phase = Signal()  # 0: columns, 1: rows
        idx = Signal(INDEX_BITS)
        m.submodules.out_fifo = ofifo = fifo.SyncFIFO(width=ResultLayout.size, depth=4)
        rd_valid = Signal(2)  # reads in flight: block RAM read latency 2
        rd_meta = Signal(data.ArrayLayout(ResultLayout, 2))
        cur_w = Signal.like(dims_w[0])
        cur_h = Signal.like(dims_h[0])
        m.d.comb += [
            cur_w.eq(Mux_(sbank, dims_w[1], dims_w[0])),
            cur_h.eq(Mux_(sbank, dims_h[1], dims_h[0])),
            col_mem.raddr.eq(Cat(idx[:cbits], sbank)),
            row_mem.raddr.eq(Cat(idx[:rbits], sbank)),
        ]
        issue = Signal()
        end_of_phase = Signal()
        # FIFO places not yet promised to a read in flight: a counter, so `issue` is two gates deep.
        credits = Signal(range(ofifo.depth + 1), init=ofifo.depth)
        # beats left in this phase after the current one: a zero test instead of an index compare
        remaining = Signal(INDEX_BITS)
        started = Signal()  # `remaining` holds this bank's column count
        m.d.sync += credits.eq(credits - issue + (ofifo.r_en & ofifo.r_rdy))
        m.d.comb += [
            issue.eq(started & (committed != 0) & (credits != 0)),
            end_of_phase.eq(remaining == 0),
        ]
        with m.If(~started & (committed != 0)):
            m.d.sync += [started.eq(1), remaining.eq(cur_w)]
        release = Signal()
        m.d.sync += [rd_valid.eq(Cat(issue, rd_valid[0])), rd_meta[1].eq(rd_meta[0])]
        with m.If(issue):
            m.d.sync += [
                rd_meta[0].axis.eq(Mux_(phase, Axis.ROW, Axis.COLUMN)),
                rd_meta[0].index.eq(idx),
                rd_meta[0].last.eq(phase & end_of_phase),
            ]
            with m.If(end_of_phase):
                m.d.sync += [idx.eq(0), phase.eq(~phase), remaining.eq(cur_h)]
                with m.If(phase):
                    m.d.comb += release.eq(1)
                    m.d.sync += [sbank.eq(~sbank), started.eq(0)]
            with m.Else():
                m.d.sync += [idx.eq(idx + 1), remaining.eq(remaining - 1)]
        m.d.sync += committed.eq(committed + commit - release)
        release_d = Signal()  # registered: the framer's bank logic must not wait on the read-out's decision
        m.d.sync += release_d.eq(release)
        m.d.comb += fr.release.eq(release_d)
        out_word = Signal(ResultLayout)
        m.d.comb += [
            out_word.eq(rd_meta[1]),
            out_word.pos.eq(Mux_(rd_meta[1].axis, row_mem.rdata, col_mem.rdata)),
            ofifo.w_en.eq(rd_valid[1]),
            ofifo.w_data.eq(out_word),
            self.o.valid.eq(ofifo.r_rdy),
            self.o.payload.eq(ofifo.r_data),
            ofifo.r_en.eq(self.o.ready),
        ]

        # busy: a frame open, tokens or results in flight, or results waiting to be read out.
        inflight = Signal(range(self.commit_delay + 2))
        with m.If(fr.o.valid):
            m.d.sync += inflight.eq(self.commit_delay + 1)
        with m.Elif(inflight != 0):
            m.d.sync += inflight.eq(inflight - 1)
        m.d.comb += self.busy.eq(
            fr.open | (fr.pending != 0) | (inflight != 0) | (committed != 0) | ofifo.r_rdy | rd_valid.any()
        )
        return m


def _fwd(dst: object, src: object) -> list:
    """Drive an always-ready stream input from an always-ready stream output."""
    return [dst.valid.eq(src.valid), dst.payload.eq(src.payload)]


def Mux_(sel, a, b):  # noqa: ANN001, ANN201, N802 - local alias keeps the read-out block readable
    from amaranth.hdl import Mux

    return Mux(sel, a, b)
