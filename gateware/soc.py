"""The PLazeR SoC: Wishbone bus, CSR bank, pixel FIFO, the laser-line pipeline, the results buffer, one IRQ.

```
 bus ──> Decoder ─┬─ CSR bank (plazer.regmap) ── config ──────────────┐
                  │        └ PIXEL port ─> FIFO ─> unpacker ─> framer ─> LaserLinePipeline ─> ResultsBuffer
                  ├─ COLS window <───────────────────────────────────────────────────────────────┤
                  ├─ ROWS window <───────────────────────────────────────────────────────────────┘
                  └─ unmapped -> err + ERRORS.UNMAPPED
```

How a frame goes (what the firmware does, docs/architecture.md): program FRAME_WIDTH/HEIGHT and the
configuration, write CTRL.START, push ``pixel_words(W, H)`` words into PIXEL (never more than the FIFO's free
space), wait for STATUS.DONE or the IRQ, read the windows.  The SoC makes the stream's framing itself (first
pixel, end of line) from FRAME_WIDTH/HEIGHT, so the host cannot send a malformed frame: a frame of the wrong
size shows up as too many words (ERRORS.PIXEL_IDLE) or too few (BUSY never clears; ABORT recovers).

Why configuration is locked while BUSY rather than shadowed: the pipeline latches its configuration on the
frame's first pixel, so a register changing between START and that pixel would make the frame depend on bus
timing.  Refusing the write (and flagging it) keeps every frame's configuration the one that was in the
registers at START.
"""

from __future__ import annotations

from amaranth import Cat, Module, Mux, ResetInserter, Signal
from amaranth.lib import fifo, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import regmap, spec

from .bus import Decoder
from .bus import Signature as BusSignature
from .csr import CSR_ADDR_WIDTH, CSRBank

__all__ = ["PlazerSoC", "PixelUnpacker", "ResultsWindow", "ADDR_WIDTH"]

ADDR_WIDTH = (regmap.ADDR_BYTES // 4 - 1).bit_length()  # 11 word-address bits


class PixelUnpacker(wiring.Component):
    """32-bit words of a packed RGB888 byte stream in, one 24-bit pixel out per clock.

    Three input words make four pixels, so the input runs at 3/4 of a word per clock while the output never
    bubbles: an 8-byte buffer accepts a word whenever at most 4 bytes remain after this cycle's pixel leaves.
    Byte 0 (bits 7:0) of a pixel is R.  Padding of a frame's last word is never emitted because the framer stops
    pulling after the frame's last pixel; the SoC clears the buffer at START.
    """

    def __init__(self) -> None:
        super().__init__({"i": In(stream.Signature(32)), "o": Out(stream.Signature(24))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        buf = Signal(64)
        cnt = Signal(range(9))  # bytes held
        m.d.comb += [self.o.valid.eq(cnt >= 3), self.o.payload.eq(buf[:24])]
        fire_o = self.o.valid & self.o.ready
        after_cnt = Signal(range(9))
        after_buf = Signal(64)
        m.d.comb += [
            after_cnt.eq(Mux(fire_o, cnt - 3, cnt)),
            after_buf.eq(Mux(fire_o, buf >> 24, buf)),
            self.i.ready.eq(after_cnt <= 4),
        ]
        with m.If(self.i.valid & self.i.ready):
            with m.Switch(after_cnt):
                for k in range(5):
                    with m.Case(k):
                        m.d.sync += buf.eq(Cat(after_buf[:8 * k], self.i.payload) if k else self.i.payload)
            m.d.sync += cnt.eq(after_cnt + 4)
        with m.Else():
            m.d.sync += [buf.eq(after_buf), cnt.eq(after_cnt)]
        return m


class ResultsWindow(wiring.Component):
    """Bus window onto one axis of the results buffer: word ``i`` = ``pos[2i] | pos[2i+1] << 16``.

    The buffer port has one read per clock with one cycle of latency, so a word takes three clocks (two reads,
    then the acknowledge).  Reads past ``words`` terminate with ``err`` (unmapped); writes are ignored.
    """

    def __init__(self, addr_width: int, words: int, index_width: int) -> None:
        self.words = words
        super().__init__({
            "bus": In(BusSignature(addr_width)),
            "addr": Out(index_width),
            "data": In(spec.POS_BITS),
            "unmapped": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        bus = self.bus
        req = bus.cyc & bus.stb
        inside = bus.adr < self.words
        lo = Signal(spec.POS_BITS)
        m.d.comb += [
            bus.err.eq(req & ~inside),
            self.unmapped.eq(req & ~inside),
            bus.dat_r.eq(Mux(inside, Cat(lo, self.data), regmap.UNMAPPED_VALUE)),
        ]
        with m.FSM():
            with m.State("IDLE"):
                m.d.comb += self.addr.eq(bus.adr << 1)
                with m.If(req & inside):
                    with m.If(bus.we):
                        m.d.comb += bus.ack.eq(1)  # read-only: a write is accepted and ignored
                    with m.Else():
                        m.next = "LO"
            with m.State("LO"):
                m.d.comb += self.addr.eq((bus.adr << 1) | 1)
                m.d.sync += lo.eq(self.data)
                m.next = "HI"
            with m.State("HI"):
                m.d.comb += bus.ack.eq(1)
                m.next = "IDLE"
        return m


class _Core(wiring.Component):
    """Everything the soft reset resets (all of the SoC but the reset strobe itself)."""

    def __init__(self, *, taps: int, max_width: int, max_height: int, fifo_depth: int) -> None:
        self.taps = taps
        self.max_width = max_width
        self.max_height = max_height
        self.fifo_depth = fifo_depth
        super().__init__({
            "bus": In(BusSignature(ADDR_WIDTH)),
            "irq": Out(1),
            "soft_reset": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        # The logic is split into small modules on purpose: Amaranth's simulator re-evaluates a module's whole
        # combinational logic whenever any signal it reads changes, so keeping the per-clock logic (framer,
        # counters) apart from the static wiring (configuration) and the bus-driven control keeps the
        # Amaranth backend fast.  In hardware the split changes nothing.
        from .pipeline import LaserLinePipeline
        from .results import ResultsBuffer

        m = Module()
        rm = regmap.REGMAP
        cols, rows = rm.window("COLS"), rm.window("ROWS")
        m.submodules.decoder = dec = Decoder(ADDR_WIDTH, [
            ("csr", 0, 1 << CSR_ADDR_WIDTH),
            ("cols", cols.offset // 4, cols.size // 4),
            ("rows", rows.offset // 4, rows.size // 4),
        ])
        wiring.connect(m, wiring.flipped(self.bus), dec.bus)
        m.submodules.csr = bank = CSRBank(rm, constants={
            "caps_max_width": self.max_width,
            "caps_max_height": self.max_height,
            "caps_taps": self.taps,
            "fifo_depth": self.fifo_depth,
        })
        wiring.connect(m, dec.csr, bank.bus)

        m.submodules.pipeline = pipe = LaserLinePipeline(
            taps=self.taps, max_width=self.max_width, max_height=self.max_height)
        m.submodules.results = res = ResultsBuffer(self.max_width, self.max_height)
        wiring.connect(m, pipe.o, res.i)

        m.submodules.cols = cwin = ResultsWindow(
            (cols.size // 4 - 1).bit_length(), min(cols.words, (self.max_width + 1) // 2), len(res.col_addr))
        m.submodules.rows = rwin = ResultsWindow(
            (rows.size // 4 - 1).bit_length(), min(rows.words, (self.max_height + 1) // 2), len(res.row_addr))
        wiring.connect(m, dec.cols, cwin.bus)
        wiring.connect(m, dec.rows, rwin.bus)
        m.d.comb += [
            res.col_addr.eq(cwin.addr), cwin.data.eq(res.col_data),
            res.row_addr.eq(rwin.addr), rwin.data.eq(res.row_data),
        ]

        # Signals shared between the small modules below (each is driven by exactly one of them).
        busy = Signal()
        start_ok = Signal()
        abort_frame = Signal()  # ABORT or an overflow: drop everything of the current frame
        flush = Signal()
        pixels = Signal(range(self.max_width * self.max_height + 1))
        px_left = Signal.like(pixels)
        px_fire = Signal()
        width, height = bank.frame_width, bank.frame_height

        # ---- configuration straight from the bank (locked while busy): static wiring
        m.submodules.config = cw = Module()
        cfg = pipe.config
        cw.d.comb += [
            cfg.width.eq(width),
            cfg.height.eq(height),
            cfg.threshold.eq(bank.threshold),
            cfg.min_weight.eq(bank.min_weight),
            cfg.weights.r.eq(bank.channel_weights_r),
            cfg.weights.g.eq(bank.channel_weights_g),
            cfg.weights.b.eq(bank.channel_weights_b),
            cfg.shift.eq(bank.coef_shift),
            cfg.weight_mode.eq(bank.ctrl_weight_mode),
            cfg.segment_mode.eq(bank.ctrl_segment_mode),
            pixels.eq(width * height),
            bank.busy.eq(busy),
            bank.status_busy.eq(busy),
            self.soft_reset.eq(bank.ctrl_soft_reset),
        ]
        for d in range(len(cfg.coef)):
            cw.d.comb += cfg.coef[d].eq(getattr(bank, f"coef{d}"))

        # ---- pixel path: PIXEL port -> FIFO -> unpacker -> framer -> pipeline
        pixel_fifo = fifo.SyncFIFOBuffered(width=32, depth=self.fifo_depth)
        unpack = PixelUnpacker()
        m.submodules.fifo = ResetInserter(flush)(pixel_fifo)
        m.submodules.unpack = ResetInserter(flush)(unpack)
        m.submodules.framer = fr = Module()
        x = Signal(range(self.max_width))
        sof = Signal()  # the next pixel is the frame's first
        fr.d.comb += [
            unpack.i.payload.eq(pixel_fifo.r_data),
            unpack.i.valid.eq(pixel_fifo.r_rdy),
            pixel_fifo.r_en.eq(unpack.i.ready),
            pipe.i.valid.eq(unpack.o.valid & (px_left != 0)),
            unpack.o.ready.eq(pipe.i.ready & (px_left != 0)),
            pipe.i.payload.r.eq(unpack.o.payload[0:8]),
            pipe.i.payload.g.eq(unpack.o.payload[8:16]),
            pipe.i.payload.b.eq(unpack.o.payload[16:24]),
            pipe.i.payload.first.eq(sof),
            pipe.i.payload.last.eq(x == width - 1),
            px_fire.eq(pipe.i.valid & pipe.i.ready),
        ]
        with fr.If(start_ok):
            fr.d.sync += [sof.eq(1), x.eq(0), px_left.eq(pixels)]
        with fr.Elif(abort_frame):
            fr.d.sync += px_left.eq(0)
        with fr.Elif(px_fire):
            fr.d.sync += [px_left.eq(px_left - 1), sof.eq(0), x.eq(Mux(x == width - 1, 0, x + 1))]

        # ---- counters of the current / last frame
        m.submodules.counters = cn = Module()
        cycles = Signal(32)
        stalls = Signal(32)
        cn.d.comb += [bank.cycles.eq(cycles), bank.stall_cycles.eq(stalls), bank.frame_count.eq(res.frame_count),
                      bank.fifo_level.eq(pixel_fifo.level)]
        with cn.If(start_ok):
            cn.d.sync += [cycles.eq(0), stalls.eq(0)]
        with cn.Elif(busy):
            cn.d.sync += cycles.eq(cycles + 1)
            with cn.If((px_left != 0) & ~px_fire):
                cn.d.sync += stalls.eq(stalls + 1)

        # ---- control: START / ABORT, the pixel port, errors, IRQ
        m.submodules.control = ct = Module()
        cfg_ok = Signal()
        words_left = Signal(range(regmap.pixel_words(self.max_width, self.max_height) + 1))
        pix_we = bank.pixel_data_we
        accept = Signal()
        overflow = Signal()
        ct.d.comb += [
            cfg_ok.eq((width >= 1) & (width <= self.max_width) & (height >= 1) & (height <= self.max_height)),
            start_ok.eq(bank.ctrl_start & ~busy & cfg_ok),
            flush.eq(abort_frame | start_ok),
            accept.eq(pix_we & busy & (words_left != 0) & pixel_fifo.w_rdy),
            overflow.eq(pix_we & busy & (words_left != 0) & ~pixel_fifo.w_rdy),
            pixel_fifo.w_data.eq(bank.pixel_data),
            pixel_fifo.w_en.eq(accept),
            abort_frame.eq(bank.ctrl_abort | overflow),
            pipe.abort.eq(abort_frame),
        ]
        with ct.If(start_ok):
            ct.d.sync += [busy.eq(1), words_left.eq((pixels * regmap.PIXEL_BYTES + 3) >> 2)]
        with ct.Elif(abort_frame):
            ct.d.sync += [busy.eq(0), words_left.eq(0)]
        with ct.Else():
            with ct.If(accept):
                ct.d.sync += words_left.eq(words_left - 1)
            with ct.If(res.done):
                ct.d.sync += busy.eq(0)

        pipe_err = Signal(16)
        pipe_any, pipe_any_q = Signal(), Signal()
        pe = pipe.errors.as_value()
        ct.d.comb += [pipe_err.eq(pe), pipe_any.eq(pe.any()), bank.pipe_errors.eq(pipe_err)]
        ct.d.sync += pipe_any_q.eq(pipe_any)
        ct.d.comb += [
            bank.status_done_set.eq(res.done),
            bank.status_done_clr.eq(start_ok),
            bank.errors_unmapped_set.eq(dec.unmapped | bank.unmapped | cwin.unmapped | rwin.unmapped),
            bank.errors_busy_write_set.eq(bank.busy_write),
            bank.errors_start_busy_set.eq(bank.ctrl_start & busy),
            bank.errors_bad_config_set.eq(bank.ctrl_start & ~busy & ~cfg_ok),
            bank.errors_pixel_idle_set.eq(pix_we & (~busy | (words_left == 0))),
            bank.errors_fifo_overflow_set.eq(overflow),
            bank.errors_framing_set.eq(pipe_any & ~pipe_any_q),
            pipe.clear_errors.eq(bank.errors_framing_wclr),
        ]
        err_any = Signal()
        ct.d.comb += err_any.eq(Cat(
            bank.errors_unmapped, bank.errors_busy_write, bank.errors_start_busy, bank.errors_bad_config,
            bank.errors_pixel_idle, bank.errors_fifo_overflow, bank.errors_framing).any())
        irq = Signal()
        ct.d.sync += irq.eq(bank.ctrl_irq_en & (bank.status_done | err_any))
        ct.d.comb += [bank.status_error.eq(err_any), bank.status_irq.eq(irq), self.irq.eq(irq)]
        return m


class PlazerSoC(wiring.Component):
    """The SoC the board tops wrap: one Wishbone subordinate port (word addresses) and one IRQ line.

    ``taps``, ``max_width``, ``max_height`` are the pipeline's elaboration parameters and are reported in
    CAPS; ``fifo_depth`` (words) in FIFO_DEPTH.  A soft reset (CTRL.SOFT_RESET) resets everything one cycle
    after the write; the bus access in that cycle is held off by one cycle, never lost.
    """

    def __init__(self, *, taps: int = spec.MAX_TAPS, max_width: int = spec.MAX_WIDTH,
                 max_height: int = spec.MAX_HEIGHT, fifo_depth: int = regmap.FIFO_DEPTH) -> None:
        if not (spec.MIN_TAPS <= taps <= spec.MAX_TAPS and taps % 2):
            raise ValueError(f"taps must be odd in {spec.MIN_TAPS}..{spec.MAX_TAPS}")
        if not (1 <= max_width <= spec.MAX_WIDTH and 1 <= max_height <= spec.MAX_HEIGHT):
            raise ValueError("max size beyond the spec")
        self.taps = taps
        self.max_width = max_width
        self.max_height = max_height
        self.fifo_depth = fifo_depth
        super().__init__({"bus": In(BusSignature(ADDR_WIDTH)), "irq": Out(1)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        core = _Core(taps=self.taps, max_width=self.max_width, max_height=self.max_height,
                     fifo_depth=self.fifo_depth)
        srst = Signal()
        m.d.sync += srst.eq(core.soft_reset)
        m.submodules.core = ResetInserter(srst)(core)
        bus = self.bus
        m.d.comb += [
            core.bus.cyc.eq(bus.cyc & ~srst),
            core.bus.stb.eq(bus.stb & ~srst),
            core.bus.we.eq(bus.we),
            core.bus.adr.eq(bus.adr),
            core.bus.dat_w.eq(bus.dat_w),
            core.bus.sel.eq(bus.sel),
            bus.dat_r.eq(core.bus.dat_r),
            bus.ack.eq(core.bus.ack & ~srst),
            bus.err.eq(core.bus.err & ~srst),
            self.irq.eq(core.irq),
        ]
        return m
