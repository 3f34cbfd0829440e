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
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import regmap, spec

from .bus import Decoder
from .bus import Signature as BusSignature
from .csr import CSR_ADDR_WIDTH, CSRBank

__all__ = ["PlazerSoC", "PixelFIFO", "PixelUnpacker", "ResultsWindow", "ADDR_WIDTH"]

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
            # after_cnt <= 4, written on cnt so the ready path does not go through the subtractor
            self.i.ready.eq(Mux(fire_o, cnt <= 7, cnt <= 4)),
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

    The buffer port has one read per clock with one cycle of latency.  Both halves are caught in flip-flops
    before they go onto the bus (the buffer's block RAM has no output register, and its 5.8 ns clock-to-out
    plus the bus multiplexers was the SoC's worst path at 150 MHz), so a word takes four clocks (two reads,
    the second half's register, then the acknowledge).  Reads past ``words`` terminate with ``err``
    (unmapped); writes are ignored.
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
        hi = Signal(spec.POS_BITS)
        m.d.comb += [
            bus.err.eq(req & ~inside),
            self.unmapped.eq(req & ~inside),
            bus.dat_r.eq(Mux(inside, Cat(lo, hi), regmap.UNMAPPED_VALUE)),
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
                m.d.sync += hi.eq(self.data)
                m.next = "ACK"
            with m.State("ACK"):
                m.d.comb += bus.ack.eq(1)
                m.next = "IDLE"
        return m


class PixelFIFO(wiring.Component):
    """First-word-fall-through FIFO (the port names of :class:`amaranth.lib.fifo.SyncFIFOBuffered`) whose
    read data comes from flip-flops, never straight from a block RAM.

    Why not ``SyncFIFOBuffered``: its ``r_data`` is the block RAM's read port itself, and on ECP5 the bare
    DP16KD clock-to-out (5.8 ns at speed 6) followed by the unpacker's byte multiplexers misses 150 MHz.
    Here the storage is the pipeline's :class:`~plazer.gateware.bram.BlockRAM` (on ECP5 builds the
    DP16KD output register, two clocks of read latency) plus one plain register (without it yosys 0.70's
    abc9 pass hit an internal assertion on the full ULX3S design), prefetched into a five-entry shift
    register whose entry 0 is ``r_data``: three reads in flight plus the word being consumed keep one word
    per clock flowing, and the fifth entry catches what is in flight when the reader stalls.  ``level``
    counts every word written and not yet read wherever it sits, so ``w_rdy``/``level`` mean what they meant
    for the old FIFO (``depth`` words of capacity; a level read right after a write already counts it).
    """

    OBUF = 5

    def __init__(self, width: int, depth: int) -> None:
        self.width, self.depth = width, depth
        super().__init__({
            "w_data": In(width), "w_en": In(1), "w_rdy": Out(1),
            "r_data": Out(width), "r_en": In(1), "r_rdy": Out(1),
            "level": Out(range(depth + 1)),
        })

    def elaborate(self, platform: object) -> Module:
        from .bram import BlockRAM

        m = Module()
        d = self.depth
        m.submodules.ram = ram = BlockRAM(self.width, d, name="pixel_fifo")
        assert ram.READ_LATENCY == 2
        produce = Signal(range(d))
        consume = Signal(range(d))
        in_ram = Signal(range(d + 1))  # written, read not yet issued
        v1, v2, v3 = Signal(), Signal(), Signal()  # a read issued 1 / 2 / 3 clocks ago (rd_q holds it at v3)
        rd_q = Signal(self.width)  # ram.rdata one clock later
        ob = [Signal(self.width, name=f"ob{i}") for i in range(self.OBUF)]
        ov = [Signal(name=f"ov{i}") for i in range(self.OBUF)]  # contiguous from entry 0
        do_w = Signal()
        do_r = Signal()
        issue = Signal()
        held = Signal(range(self.OBUF + 3))
        m.d.comb += [
            self.w_rdy.eq(self.level != d),
            do_w.eq(self.w_en & self.w_rdy),
            self.r_rdy.eq(ov[0]),
            self.r_data.eq(ob[0]),
            do_r.eq(self.r_en & ov[0]),
            held.eq(sum(ov) + v1 + v2 + v3),
            issue.eq((in_ram != 0) & (held < self.OBUF)),
            ram.waddr.eq(produce), ram.wdata.eq(self.w_data), ram.we.eq(do_w),
            ram.raddr.eq(consume),
        ]

        def wrap(ptr: Signal) -> object:
            return Mux(ptr == d - 1, 0, ptr + 1)

        with m.If(do_w):
            m.d.sync += produce.eq(wrap(produce))
        with m.If(issue):
            m.d.sync += consume.eq(wrap(consume))
        m.d.sync += [
            in_ram.eq(in_ram + do_w - issue),
            self.level.eq(self.level + do_w - do_r),
            v1.eq(issue),
            v2.eq(v1),
            v3.eq(v2),
            rd_q.eq(ram.rdata),
        ]
        # Output shift register: pop shifts down by one, the arriving word lands in the first free entry.
        for i in range(self.OBUF):
            nxt_v = ov[i + 1] if i + 1 < self.OBUF else 0
            nxt_d = ob[i + 1] if i + 1 < self.OBUF else ob[i]
            post_v = Mux(do_r, nxt_v, ov[i])
            post_d = Mux(do_r, nxt_d, ob[i])
            below = 1 if i == 0 else Mux(do_r, ov[i], ov[i - 1])  # entry i-1 holds a word after the pop
            land = v3 & ~post_v & below
            m.d.sync += [ov[i].eq(post_v | land), ob[i].eq(Mux(land, rd_q, post_d))]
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
            rm.caps.max_width: self.max_width,
            rm.caps.max_height: self.max_height,
            rm.caps.taps: self.taps,
            rm.fifo_depth.value: self.fifo_depth,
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
        # Timing (150 MHz on ECP5): the bus-visible effects of START/ABORT (BUSY, the lock, the errors, the
        # FIFO's flush) act in the cycle of the write as before, but what fans out into the framer, the
        # unpacker and the pipeline acts one clock later from registered pulses (start_q, abort_q), and the
        # frame's pixel count is a register (one multiplier, nothing else, between it and FRAME_WIDTH/HEIGHT).
        busy = Signal()
        start_ok = Signal()
        start_q = Signal()
        abort_frame = Signal()  # ABORT or an overflow: drop everything of the current frame
        abort_q = Signal()
        flush = Signal()
        pixels = Signal(range(self.max_width * self.max_height + 1))  # registered width * height
        one_pixel = Signal()  # registered: the frame is 1x1 (its word count is 1)
        px_left = Signal.like(pixels)
        px_fire = Signal()
        width, height = bank.frame_width.data, bank.frame_height.data

        # ---- configuration straight from the bank (locked while busy): static wiring
        m.submodules.config = cw = Module()
        cfg = pipe.config
        cw.d.comb += [
            cfg.width.eq(width),
            cfg.height.eq(height),
            cfg.threshold.eq(bank.threshold.data),
            cfg.min_weight.eq(bank.min_weight.data),
            cfg.weights.r.eq(bank.channel_weights.r.data),
            cfg.weights.g.eq(bank.channel_weights.g.data),
            cfg.weights.b.eq(bank.channel_weights.b.data),
            cfg.shift.eq(bank.coef_shift.data),
            cfg.weight_mode.eq(bank.ctrl.weight_mode.data),
            cfg.segment_mode.eq(bank.ctrl.segment_mode.data),
            bank.busy.eq(busy),
            bank.status.busy.data.eq(busy),
            self.soft_reset.eq(bank.ctrl.soft_reset.strobe),
        ]
        for d in range(len(cfg.coef)):
            cw.d.comb += cfg.coef[d].eq(bank.field(regmap.COEFS[d].value).data)
        # FRAME_WIDTH/HEIGHT written at the latest the clock before START: the products are ready when
        # start_q (one clock after START) uses them.
        cw.d.sync += [pixels.eq(width * height), one_pixel.eq((width == 1) & (height == 1))]

        # ---- pixel path: PIXEL port -> FIFO -> unpacker -> framer -> pipeline
        pixel_fifo = PixelFIFO(32, self.fifo_depth)
        unpack = PixelUnpacker()
        # The FIFO flushes in the cycle of ABORT/overflow (a FIFO_LEVEL read right after ABORT reads 0).  It
        # needs no flush at START: START is only taken while idle, and idle means empty (a frame completes
        # only once its last word has been taken; PIXEL writes while idle are dropped; aborts flush), so the
        # frame-size check stays out of the FIFO's reset path.  The unpacker, which may hold the last word's
        # padding, flushes one clock after START/ABORT, before any word can reach it.
        m.submodules.fifo = ResetInserter(flush)(pixel_fifo)
        m.submodules.unpack = ResetInserter(start_q | abort_q)(unpack)
        m.submodules.framer = fr = Module()
        x = Signal(range(self.max_width))
        sof = Signal()  # the next pixel is the frame's first
        px_any = Signal()  # px_left != 0, as a register
        s_in = Signal(26)  # r, g, b, first, last
        main_v, skid_v = Signal(), Signal()
        main_d, skid_d = Signal(26), Signal(26)
        fr.d.comb += [
            unpack.i.payload.eq(pixel_fifo.r_data),
            unpack.i.valid.eq(pixel_fifo.r_rdy),
            pixel_fifo.r_en.eq(unpack.i.ready),
            s_in.eq(Cat(unpack.o.payload, sof, x == width - 1)),
            unpack.o.ready.eq(~skid_v & px_any),
            px_fire.eq(unpack.o.valid & unpack.o.ready),
            pipe.i.valid.eq(main_v),
            pipe.i.payload.r.eq(main_d[0:8]),
            pipe.i.payload.g.eq(main_d[8:16]),
            pipe.i.payload.b.eq(main_d[16:24]),
            pipe.i.payload.first.eq(main_d[24]),
            pipe.i.payload.last.eq(main_d[25]),
        ]
        # Skid buffer between the framing and the pipeline: the pipeline's (combinational) ready stops at
        # these registers instead of running on through the unpacker into the FIFO (the worst path at 94 MHz).
        with fr.If(abort_q):
            fr.d.sync += [main_v.eq(0), skid_v.eq(0)]
        with fr.Elif(~main_v | pipe.i.ready):
            with fr.If(skid_v):
                fr.d.sync += [main_d.eq(skid_d), main_v.eq(1), skid_v.eq(0)]
            with fr.Else():
                fr.d.sync += [main_d.eq(s_in), main_v.eq(px_fire)]
        with fr.Elif(px_fire):
            fr.d.sync += [skid_d.eq(s_in), skid_v.eq(1)]
        with fr.If(start_q):
            fr.d.sync += [sof.eq(1), x.eq(0), px_left.eq(pixels), px_any.eq(1)]
        with fr.Elif(abort_q):
            fr.d.sync += [px_left.eq(0), px_any.eq(0)]
        with fr.Elif(px_fire):
            fr.d.sync += [px_left.eq(px_left - 1), px_any.eq(px_left != 1), sof.eq(0),
                          x.eq(Mux(x == width - 1, 0, x + 1))]

        # ---- counters of the current / last frame
        m.submodules.counters = cn = Module()
        cycles = Signal(32)
        stalls = Signal(32)
        cn.d.comb += [bank.cycles.data.eq(cycles), bank.stall_cycles.data.eq(stalls),
                      bank.frame_count.data.eq(res.frame_count), bank.fifo_level.data.eq(pixel_fifo.level)]
        with cn.If(start_q):  # the clock after START counts, as a busy cycle and (no pixel yet) a stall
            cn.d.sync += [cycles.eq(1), stalls.eq(1)]
        with cn.Elif(busy):
            cn.d.sync += cycles.eq(cycles + 1)
            with cn.If(px_any & ~px_fire):
                cn.d.sync += stalls.eq(stalls + 1)

        # ---- control: START / ABORT, the pixel port, errors, IRQ
        m.submodules.control = ct = Module()
        cfg_ok = Signal()
        # Words the frame still takes.  words_left is loaded at start_q (when ``pixels`` is valid), so in
        # that clock the frame takes a word whatever words_left says (every frame is at least one word);
        # have_words is ``words_left != 0`` as a register.
        words_left = Signal(range(regmap.pixel_words(self.max_width, self.max_height) + 1))
        have_words = Signal()
        wants = Signal()  # the frame takes a word now
        pix_we = bank.pixel.strobe
        accept = Signal()
        overflow = Signal()
        assert regmap.PIXEL_BYTES == 3
        bytes_ = Signal(range(3 * self.max_width * self.max_height + 4))
        ct.d.comb += [
            cfg_ok.eq((width >= 1) & (width <= self.max_width) & (height >= 1) & (height <= self.max_height)),
            start_ok.eq(bank.ctrl.start.strobe & ~busy & cfg_ok),
            flush.eq(abort_frame),
            wants.eq(busy & (start_q | have_words)),
            accept.eq(pix_we & wants & pixel_fifo.w_rdy),
            overflow.eq(pix_we & wants & ~pixel_fifo.w_rdy),
            pixel_fifo.w_data.eq(bank.pixel.data),
            pixel_fifo.w_en.eq(accept),
            abort_frame.eq(bank.ctrl.abort.strobe | overflow),
            pipe.abort.eq(abort_q),
            bytes_.eq((pixels << 1) + pixels),
        ]
        ct.d.sync += [start_q.eq(start_ok), abort_q.eq(abort_frame)]
        with ct.If(start_ok):
            ct.d.sync += busy.eq(1)
        with ct.Elif(abort_frame):
            ct.d.sync += [busy.eq(0), words_left.eq(0), have_words.eq(0)]
        with ct.Else():
            with ct.If(start_q):  # pixel_words(W, H) = (3 W H + 3) >> 2, less the word taken now
                ct.d.sync += [words_left.eq(Mux(accept, (bytes_ - 1) >> 2, (bytes_ + 3) >> 2)),
                              have_words.eq(~(accept & one_pixel))]
            with ct.Elif(accept):
                ct.d.sync += [words_left.eq(words_left - 1), have_words.eq(words_left != 1)]
            with ct.If(res.done):
                ct.d.sync += busy.eq(0)

        errors = bank.errors
        pipe_err = Signal(16)
        pipe_any, pipe_any_q = Signal(), Signal()
        pe = pipe.errors.as_value()
        ct.d.comb += [pipe_err.eq(pe), pipe_any.eq(pe.any()), bank.pipe_errors.data.eq(pipe_err)]
        ct.d.sync += pipe_any_q.eq(pipe_any)
        ct.d.comb += [
            bank.status.done.set.eq(res.done),
            bank.status.done.clr.eq(start_ok),
            errors.unmapped.set.eq(dec.unmapped | bank.unmapped | cwin.unmapped | rwin.unmapped),
            errors.busy_write.set.eq(bank.busy_write),
            errors.bad_value.set.eq(bank.bad_value),
            errors.start_busy.set.eq(bank.ctrl.start.strobe & busy),
            errors.bad_config.set.eq(bank.ctrl.start.strobe & ~busy & ~cfg_ok),
            errors.pixel_idle.set.eq(pix_we & ~wants),
            errors.fifo_overflow.set.eq(overflow),
            errors.framing.set.eq(pipe_any & ~pipe_any_q),
            pipe.clear_errors.eq(errors.framing.cleared),
        ]
        irq = Signal()
        ct.d.sync += irq.eq(bank.ctrl.irq_en.data & (bank.status.done.data | errors.any))
        ct.d.comb += [bank.status.error.data.eq(errors.any), bank.status.irq.data.eq(irq), self.irq.eq(irq)]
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
