"""The PLazeR SoC: Wishbone bus, CSR bank, pixel FIFO, the laser-line pipeline, the results buffer, one IRQ.

```
 bus ──> Decoder ─┬─ CSR bank (plazer.regmap) ── config ──────────────┐
                  │        └ PIXEL port ─> FIFO ─> unpacker ─> framer ─> LaserLinePipeline ─> ResultsBuffer
                  ├─ COLS window <───────────────────────────────────────────────────────────────┤
                  ├─ ROWS window <───────────────────────────────────────────────────────────────┘
                  └─ unmapped -> err + ERRORS.UNMAPPED
```

A camera build (``camera=True``, docs/camera.md "The camera in the SoC") adds the camera input beside the PIXEL
port: ``CameraFront`` (DVP, laser strobe) and the framing both feed a ``SourceSelect`` before the pipeline
(CAMERA_CTRL.SOURCE), an ``SCCBPort`` behind SCCB_CMD/SCCB_STATUS configures the sensor, and with
``packets=True`` every camera frame's results also leave as a packet (``ResultsStream``, behind a queue that
holds a whole frame, so the pipeline never waits for the link).  Camera frames commit to the windows and set
STATUS.DONE like host frames.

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

from amaranth import Array, Cat, Module, Mux, ResetInserter, ResetSignal, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import regmap, spec

from .bus import Decoder
from .bus import Signature as BusSignature
from .camera import CameraFront, ResultsStream, SCCBPort, SourceSelect, forward_pads
from .csr import CSR_ADDR_WIDTH, CSRBank
from .dsp import LATENCY as MULTIPLY_LATENCY
from .dsp import registered_multiply
from .dvp import DVPPads
from .layouts import PixelLayout
from .packetizer import PacketByteLayout, PacketPositionLayout
from .sccb import SCCBPads
from .stream import BlockQueue, SkidBuffer

__all__ = [
    "PlazerSoC", "PixelUnpacker", "ResultsWindow", "FrameControl", "PixelPort", "PixelFraming", "Counters",
    "ErrorBlock", "Interrupt", "frame_signature", "RGBLayout", "ErrorsLayout", "ADDR_WIDTH", "addr_width",
]

def addr_width(rm: regmap.RegisterMap) -> int:
    """Word-address bits of a build's bus (its register block and results space)."""
    return (rm.addr_bytes // 4 - 1).bit_length()


#: Word-address bits of the default build (12); a build's own is :attr:`PlazerSoC.addr_width`.
ADDR_WIDTH = addr_width(regmap.REGMAP)

#: One pixel as the PIXEL port's byte stream carries it (byte 0 of a pixel is R).
RGBLayout = data.StructLayout({"r": spec.PIXEL_BITS, "g": spec.PIXEL_BITS, "b": spec.PIXEL_BITS})

#: The ERRORS register's fields by name, as the error block takes its events and sets the sticky bits.
ErrorsLayout = data.StructLayout({f.attr: f.width for f in sorted(regmap.REGMAP.errors.fields, key=lambda f: f.lsb)})

_SIZE_BITS = regmap.FRAME_SIZE_BITS  # FRAME_WIDTH/HEIGHT as the bank holds them
SCCB_HZ = 100e3  # the SCCB's standard rate (OmniVision SCCB specification)
_LEVEL_EVENTS = ("framing", "camera")  # ERRORS fields set by the rising edge of a level (see ErrorBlock)


class PixelUnpacker(wiring.Component):
    """32-bit words of a packed RGB888 byte stream in, one 24-bit pixel out per clock.

    Three words make four pixels.  ``phase`` says which of the four comes next; it takes bytes from the
    word offered on ``i`` and from ``held``, the word taken before: pixel 0 is the offered word's bytes 0-2,
    pixel 1 the held word's byte 3 and the offered word's bytes 0-1, pixel 2 the held bytes 2-3 and the
    offered byte 0, pixel 3 the held bytes 1-3 (no word taken).  So the output never bubbles while words
    come, and the pixel is a four-way choice by a flip-flop: no byte counter or shifter between the FIFO and
    the pipeline.  Byte 0 (bits 7:0) of a pixel is R.  The padding of a frame's last word is never emitted
    because the framer stops pulling after the frame's last pixel; the SoC resets the phase at START.

    The pixel goes out of a flip-flop register (a clock of latency, still one pixel per clock): the word
    arrives from the FIFO's output ring through its read-pointer multiplexer, and that, the four-way choice
    and the skid buffer behind would not fit one 150 MHz clock together.
    """

    def __init__(self) -> None:
        super().__init__({"i": In(stream.Signature(32)), "o": Out(stream.Signature(RGBLayout))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        phase = Signal(range(4))
        held = Signal(32, reset_less=True)  # the word taken last (``phase`` says which bytes are left)
        pixel = Signal(RGBLayout, reset_less=True)  # ``o.valid`` says whether it holds one
        word = self.i.payload
        pixels = Array([word[0:24], Cat(held[24:32], word[0:16]), Cat(held[16:32], word[0:8]), held[8:32]])
        advance = ~self.o.valid | self.o.ready  # the output register takes the next pixel, if there is one
        m.d.comb += [
            self.o.payload.eq(pixel),
            self.i.ready.eq(advance & (phase != 3)),
        ]
        with m.If(advance):
            m.d.sync += [pixel.eq(pixels[phase]), self.o.valid.eq((phase == 3) | self.i.valid)]
            with m.If((phase == 3) | self.i.valid):
                m.d.sync += phase.eq(phase + 1)
        with m.If(self.i.valid & self.i.ready):
            m.d.sync += held.eq(word)
        return m


class ResultsWindow(wiring.Component):
    """The bus onto the results buffer: every window's column and row areas (:class:`plazer.regmap.ResultsSpace`).

    A word address inside the space is ``(window, axis, word)`` from its high bits down; word ``i`` of an area
    is ``pos[2i] | pos[2i+1] << 16`` of frame column (row) ``2i`` and ``2i+1``.  The buffer port takes one
    address per clock and answers ``latency`` clocks later (its block RAMs read through their output
    register).  Both halves are caught in flip-flops before they go onto the bus, so a word takes ``latency
    + 3`` clocks (the two addresses, the wait, the second half's register, then the acknowledge).  Reads of
    a window the build lacks or past an area's words terminate with ``err`` (unmapped); writes are ignored.
    ``registered``: the address check is caught in a clock of its own and every answer comes from flip-flops
    (one clock more per access).
    """

    def __init__(self, space: regmap.ResultsSpace, index_width: int, latency: int, *,
                 registered: bool = False) -> None:
        self.space = space
        self.latency = latency
        self.registered = registered
        self.word_bits = (space.area_bytes // 4 - 1).bit_length()
        self.window_bits = max(1, (space.windows - 1).bit_length())
        super().__init__({
            "bus": In(BusSignature((space.size // 4 - 1).bit_length())),
            "window": Out(range(max(2, space.windows))),
            "axis": Out(1),  # 0: COLS, 1: ROWS (gateware.layouts.Axis)
            "index": Out(index_width),
            "data": In(spec.POS_BITS),
            "unmapped": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        bus = self.bus
        sp = self.space
        req = bus.cyc & bus.stb
        word = bus.adr[:self.word_bits]
        axis = bus.adr[self.word_bits]
        window = bus.adr[self.word_bits + 1:]
        inside = Signal()
        m.d.comb += inside.eq((window < sp.windows)
                              & Mux(axis, word < sp.row_words, word < sp.col_words))
        # Between reads the two halves hold the unmapped value, which is what a read past an area's words
        # (answered with ``err`` at once) returns: the read data then needs no multiplexer behind the address
        # compare.
        unmapped = regmap.UNMAPPED_VALUE
        lo = Signal(spec.POS_BITS, init=unmapped & 0xFFFF)
        hi = Signal(spec.POS_BITS, init=unmapped >> 16)
        clock = Signal(range(self.latency + 2))  # clocks since the low half's address went out
        m.d.comb += [
            bus.dat_r.eq(Cat(lo, hi)),
            self.window.eq(window),
            self.axis.eq(axis),
        ]

        def decide(ok: object) -> None:
            """The access is answered (a write, or an address outside) or its read begins."""
            m.d.comb += [bus.err.eq(~ok), self.unmapped.eq(~ok), self.index.eq(word << 1)]
            with m.If(ok & bus.we):
                m.d.comb += bus.ack.eq(1)  # read-only: a write is accepted and ignored
            with m.If(ok & ~bus.we):
                m.d.sync += clock.eq(1)
                m.next = "READ"
            with m.Else():
                m.next = "IDLE"

        inside_q = Signal()
        with m.FSM():
            with m.State("IDLE"):
                m.d.comb += self.index.eq(word << 1)
                with m.If(req):
                    if self.registered:
                        m.d.sync += inside_q.eq(inside)
                        m.next = "DECIDE"
                    else:
                        decide(inside)
            if self.registered:
                with m.State("DECIDE"):  # the answer from flip-flops
                    decide(inside_q)
            with m.State("READ"):
                m.d.comb += self.index.eq((word << 1) | 1)
                m.d.sync += clock.eq(clock + 1)
                with m.If(clock == self.latency):
                    m.d.sync += lo.eq(self.data)
                with m.If(clock == self.latency + 1):
                    m.d.sync += hi.eq(self.data)
                    m.next = "ACK"
            with m.State("ACK"):
                m.d.comb += bus.ack.eq(1)
                m.d.sync += [lo.eq(unmapped & 0xFFFF), hi.eq(unmapped >> 16)]
                m.next = "IDLE"
        return m


def frame_signature(max_width: int, max_height: int) -> wiring.Signature:
    """What :class:`FrameControl` tells the parts that follow a frame (pixel port, framing, counters).

    ``busy``: a frame is armed.  ``start``/``abort``: one-clock pulses one clock after a frame was armed /
    dropped (registered: they fan out into the unpacker, the framing and the pipeline); ``restart``: either
    of them, as its own flip-flop (a reset taken from one flip-flop needs no gate in front of it).
    ``cancel``: CTRL.ABORT drops the frame in this clock (a flip-flop; the FIFO empties at once; a FIFO
    overflow drops the frame too, and the pixel port empties its FIFO for that itself).  ``wants``: the
    frame takes a pixel word in this clock.  ``pixels``: FRAME_WIDTH x FRAME_HEIGHT, a register.
    """
    return wiring.Signature({
        "busy": Out(1), "start": Out(1), "abort": Out(1), "restart": Out(1), "cancel": Out(1), "wants": Out(1),
        "pixels": Out(range(max_width * max_height + 1)),
    })


class FrameControl(wiring.Component):
    """START / ABORT / BUSY, the frame-size check and the count of pixel words the frame still takes.

    START and ABORT come from the bus as strobes a clock after the write and act one clock later, from
    flip-flops (the CSR bank samples every register read two clocks after it is presented, so the firmware
    sees no difference).  ``lock`` (the CSR bank's configuration lock)
    already covers the clock between START and BUSY.

    FRAME_WIDTH/HEIGHT may be written as late as the clock before START.  The pixel count is one DSP multiply
    with registered operands and product, so it is ready at ``frame.start`` (one clock after START was
    taken); the frame's word count, two clocks later.  The frame takes a word at ``frame.start`` whatever its
    size (every frame is at least one word) and in the next two clocks as far as its size allows; from then
    on the count of words left decides.
    """

    def __init__(self, max_width: int, max_height: int) -> None:
        self.max_width, self.max_height = max_width, max_height
        self.max_words = regmap.pixel_words(max_width, max_height)
        super().__init__({
            "start": In(1), "abort": In(1),  # CTRL.START / CTRL.ABORT strobes
            "camera": In(1),  # the camera is the frame source: START is refused as if BUSY
            "width": In(_SIZE_BITS), "height": In(_SIZE_BITS),
            "done": In(1),  # the results buffer finished the frame
            "accept": In(1), "overflow": In(1),  # the pixel port took a word / found the FIFO full
            "frame": Out(frame_signature(max_width, max_height)),
            "lock": Out(1),
            "pipe_abort": Out(1),  # frame.abort, a flip-flop of its own for the pipeline's framer
            "armed": Out(1),  # START was taken (clears DONE)
            "start_busy": Out(1), "bad_config": Out(1),  # START refused: busy / sizes out of range
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        frame = self.frame
        start, abort, size_ok, camera = Signal(), Signal(), Signal(), Signal()
        m.d.sync += [
            start.eq(self.start), abort.eq(self.abort), camera.eq(self.camera),
            size_ok.eq((self.width >= 1) & (self.width <= self.max_width)
                       & (self.height >= 1) & (self.height <= self.max_height)),
        ]
        assert MULTIPLY_LATENCY == 2  # FRAME_* written the clock before START -> pixels at frame.start
        m.d.comb += frame.pixels.eq(registered_multiply(
            m, self.width[:18], self.height[:18], len(frame.pixels), "pixels", platform))
        take = Signal()
        flush = Signal()  # the frame is dropped in this clock: ABORT or a FIFO overflow
        m.d.comb += [
            take.eq(start & ~frame.busy & ~camera & size_ok),
            frame.cancel.eq(abort),
            flush.eq(abort | self.overflow),
            self.armed.eq(take),
            self.lock.eq(frame.busy | (start & ~camera & size_ok)),
            self.start_busy.eq(start & (frame.busy | camera)),
            self.bad_config.eq(start & ~frame.busy & ~camera & ~size_ok),
        ]
        m.d.sync += [frame.start.eq(take), frame.abort.eq(flush), frame.restart.eq(take | flush)]
        # The pipeline's framer takes the abort into its ``ready``: from frame.abort's flip-flop, which the
        # framing and the FIFO share, that route crossed the chip.  The ``_fanout`` name keeps yosys from
        # merging the copy back (plazer.build.toolchain.KEEP_COPIES).
        pipe_abort = Signal(name="pipe_abort_fanout")
        m.d.sync += pipe_abort.eq(flush)
        m.d.comb += self.pipe_abort.eq(pipe_abort)
        with m.If(take):
            m.d.sync += frame.busy.eq(1)
        with m.Elif(flush | self.done):
            m.d.sync += frame.busy.eq(0)

        # The word count pixel_words(W, H) = ceil(3 W H / 4) is ready two clocks after the pixel count
        # (``load``; the DSP's output route and two adders do not fit one 150 MHz clock).  Until then the
        # frame takes words as far as its size allows (every frame takes one word, more than one from 2
        # pixels up, more than two from 3, more than three from 5); at ``load`` the words left are the count
        # less the words taken so far.
        assert regmap.PIXEL_BYTES == 3
        pixels_q = Signal.like(frame.pixels)
        # words_less[k] = pixel_words - k = (3 p + 3 - 4 k) >> 2, one adder each, ready at ``load``: there the
        # words left are only chosen by the words taken so far (0..3), with no subtractor after that choice
        words_less = [Signal(range(self.max_words + 1), name=f"words_less_{k}") for k in range(4)]
        small = Signal(data.ArrayLayout(1, 5))  # small[n]: the frame has at most n pixels (n = 1, 2, 4)
        after = Signal(2)  # the clock after frame.start / the one after that
        early = Signal(range(3))  # words taken at frame.start and in the clock after
        load = after[1]
        m.d.sync += [
            pixels_q.eq(frame.pixels),
            *(words_less[k].eq(((pixels_q << 1) + pixels_q + 3 - 4 * k) >> 2) for k in range(4)),
            after.eq(Cat(frame.start, after[0])),
        ]
        # ``small`` from the sizes rather than the pixel count (the DSP's output is late in its clock): while a
        # frame runs the sizes are locked, and from START on they are those of the frame (both at least 1).
        w, h = self.width, self.height
        m.d.sync += [
            small[1].eq((w == 1) & (h == 1)),
            small[2].eq(((w == 1) & (h <= 2)) | ((w == 2) & (h == 1))),
            small[4].eq(((w == 1) & (h <= 4)) | ((w == 2) & (h <= 2)) | ((w <= 4) & (h == 1))),
        ]
        with m.If(frame.start):
            m.d.sync += early.eq(self.accept)
        with m.Elif(after[0]):
            m.d.sync += early.eq(early + self.accept)
        # At ``load`` the clock's own word (``accept``, the end of a long path from the bus) only chooses
        # between two values already computed from registers: the words left with and without it.
        rest = [Signal.like(words_less[0], name=f"rest_{k}") for k in range(2)]  # words - early - k
        m.d.comb += [rest[k].eq(Array(words_less[k:k + 3])[early]) for k in range(2)]

        def more(taken: object) -> object:
            """Whether a frame of ``small`` has words left after ``taken`` (0..3) were taken."""
            return Mux(taken == 0, 1, Mux(taken == 1, ~small[1], Mux(taken == 2, ~small[2], ~small[4])))

        left = Signal(range(self.max_words + 1))
        have = Signal()  # ``left != 0``, as a register
        overflowed = Signal()  # a FIFO overflow dropped the frame in the last clock
        m.d.sync += overflowed.eq(self.overflow)
        # Whether the frame takes a word in the clock after frame.start and at ``load``, decided a clock
        # earlier into flip-flops (from the words taken by then, the clock's own included), so ``wants`` is
        # one gate over flip-flops: it is the start of ``accept``, which enables the FIFO and the counts.
        wants_after, wants_load = Signal(), Signal()
        taken = early + self.accept  # words taken by the end of this clock (at frame.start: early is stale)
        m.d.sync += [
            wants_after.eq(frame.start & ~(self.accept & small[1])),
            wants_load.eq(after[0] & ~((taken == 1) & small[1]) & ~((taken == 2) & small[2])),
        ]
        m.d.comb += frame.wants.eq(frame.busy & (frame.start | wants_after | wants_load | have))
        # Cleared a clock after an overflow (BUSY is already low then, so ``have`` is not looked at; the
        # next frame's ``load`` is three clocks after its START at the earliest).  START and ABORT in one
        # write: START wins, as for BUSY.
        with m.If((abort & ~take) | overflowed):
            m.d.sync += [left.eq(0), have.eq(0)]
        with m.Elif(load & frame.busy):
            m.d.sync += [
                left.eq(Mux(self.accept, rest[1], rest[0])),
                have.eq(Mux(self.accept, more(early + 1), more(early))),
            ]
        with m.Elif(self.accept & have):
            m.d.sync += [left.eq(left - 1), have.eq(left != 1)]
        return m


class PixelPort(wiring.Component):
    """The PIXEL register's words into the pixel FIFO, for the frame that wants them.

    The bus strobe and word are registered first, so the bus-write decode ends at a flip-flop; the FIFO
    empties at ``frame.cancel`` (ABORT) and one clock after an overflow.  ``level`` is FIFO_LEVEL: the words in
    the FIFO (up to its depth; the two of a skid buffer after it and the one the unpacker holds are not
    counted, so the host's free space, FIFO_DEPTH - FIFO_LEVEL, is always room in the FIFO).  The skid buffer
    puts flip-flops between the FIFO's output ring (a read-pointer multiplexer) and the unpacker's choice of
    bytes.  A word the frame does not want is dropped (``idle_write``,
    ERRORS.PIXEL_IDLE); one the FIFO has no room for drops the frame (``overflow``, ERRORS.FIFO_OVERFLOW,
    then frame control drops the frame).
    """

    def __init__(self, max_width: int, max_height: int, depth: int) -> None:
        self.depth = depth
        super().__init__({
            "we": In(1), "data": In(32),
            "frame": In(frame_signature(max_width, max_height)),
            "o": Out(stream.Signature(32)),
            "level": Out(range(depth + 1)),
            "accept": Out(1), "overflow": Out(1), "idle_write": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        frame = self.frame
        # The FIFO empties one clock after an overflow (from a flip-flop: the overflow's decode would otherwise
        # run on into the reset of every FIFO flip-flop), at once on an ABORT (already a flip-flop).  In that
        # one clock nothing can enter (the overflow dropped the frame, so no frame wants a word) and
        # ``level`` reads 0, so FIFO_LEVEL and the FIFO behave as if it had emptied with the overflow.
        overflowed = Signal()
        m.submodules.queue = queue = ResetInserter(frame.cancel | overflowed)(BlockQueue(32, self.depth))
        m.submodules.out = out = ResetInserter(frame.cancel | overflowed)(SkidBuffer(32))
        we = Signal()
        word = Signal(32)
        m.d.sync += [we.eq(self.we), word.eq(self.data), overflowed.eq(self.overflow)]
        m.d.comb += [
            queue.i.payload.eq(word),
            queue.i.valid.eq(we & frame.wants),
            self.accept.eq(queue.i.valid & queue.i.ready),
            self.overflow.eq(queue.i.valid & ~queue.i.ready),
            self.idle_write.eq(we & ~frame.wants),
            self.level.eq(Mux(overflowed, 0, queue.level)),
        ]
        wiring.connect(m, queue.o, out.i)
        wiring.connect(m, out.o, wiring.flipped(self.o))
        return m


class PixelFraming(wiring.Component):
    """Pixel words -> pixels with their framing (first pixel, end of line) -> the pipeline's input.

    The SoC makes the framing itself from FRAME_WIDTH/HEIGHT, so the host cannot send a malformed frame.  A
    skid buffer sits before the pipeline: the pipeline's combinational ``i.ready`` stops at its flip-flops
    instead of running on through the unpacker into the FIFO.  ``pending``: the frame has pixels to come;
    ``taken``: one was framed in this clock (the counters tell stalls from these).
    """

    def __init__(self, max_width: int, max_height: int) -> None:
        self.max_width = max_width
        super().__init__({
            "frame": In(frame_signature(max_width, max_height)),
            "width": In(_SIZE_BITS),
            "i": In(stream.Signature(32)),
            "o": Out(stream.Signature(PixelLayout)),
            "pending": Out(1), "taken": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        frame = self.frame
        # The unpacker may hold the last word's padding: it empties at every frame's start and abort, before
        # any word of the next frame can reach it.
        m.submodules.unpack = unpack = ResetInserter(frame.restart)(PixelUnpacker())
        m.submodules.skid = skid = ResetInserter(frame.abort)(SkidBuffer(PixelLayout))
        wiring.connect(m, wiring.flipped(self.i), unpack.i)
        wiring.connect(m, skid.o, wiring.flipped(self.o))

        x = Signal(range(self.max_width))
        x_last = Signal.like(x)  # FRAME_WIDTH - 1; FRAME_WIDTH is locked while a frame runs
        sof = Signal()  # the next pixel is the frame's first
        left = Signal.like(frame.pixels)
        pix = unpack.o.payload
        m.d.sync += x_last.eq(self.width - 1)
        m.d.comb += [
            skid.i.payload.r.eq(pix.r), skid.i.payload.g.eq(pix.g), skid.i.payload.b.eq(pix.b),
            skid.i.payload.first.eq(sof),
            skid.i.payload.last.eq(x == x_last),
            skid.i.valid.eq(unpack.o.valid & self.pending),
            unpack.o.ready.eq(skid.i.ready & self.pending),
            self.taken.eq(skid.i.valid & skid.i.ready),
        ]
        with m.If(frame.start):
            m.d.sync += [sof.eq(1), x.eq(0), left.eq(frame.pixels), self.pending.eq(1)]
        with m.Elif(frame.abort):
            m.d.sync += [left.eq(0), self.pending.eq(0)]
        with m.Elif(self.taken):
            m.d.sync += [left.eq(left - 1), self.pending.eq(left != 1), sof.eq(0),
                         x.eq(Mux(x == x_last, 0, x + 1))]
        return m


class Counters(wiring.Component):
    """CYCLES and STALL_CYCLES of the current / last frame: busy clocks from the clock after START, and
    those of them in which the frame had pixels to come but none was framed (the pipeline waited for the
    bus)."""

    def __init__(self, max_width: int, max_height: int) -> None:
        super().__init__({
            "frame": In(frame_signature(max_width, max_height)),
            "pending": In(1), "taken": In(1),
            "cycles": Out(32), "stalls": Out(32),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        # A stall is counted a clock after it happens, from a flip-flop: ``taken`` is the framing's
        # handshake with the pipeline, and the counters sit by the register bank, across the chip from it.
        # The count is final a clock after BUSY falls, long before a read that saw DONE can sample it.
        stalled = Signal()
        m.d.sync += stalled.eq(self.frame.busy & ~self.frame.start & self.pending & ~self.taken)
        with m.If(self.frame.start):  # that clock counts, as a busy cycle and (no pixel yet) a stall
            m.d.sync += [self.cycles.eq(1), self.stalls.eq(1)]
        with m.Else():
            with m.If(self.frame.busy):
                m.d.sync += self.cycles.eq(self.cycles + 1)
            with m.If(stalled):
                m.d.sync += self.stalls.eq(self.stalls + 1)
        return m


class ErrorBlock(wiring.Component):
    """The ERRORS register's hardware side: one event per field in, the sticky fields' set inputs out.

    Every event is a one-clock pulse except ``framing`` and ``camera``, the pipeline's and the camera input's
    "any sticky flag is set" levels: a rising edge sets ERRORS.FRAMING / ERRORS.CAMERA (the flags themselves
    stay in PIPE_ERRORS / CAMERA_STATUS until that bit is cleared).
    """

    def __init__(self) -> None:
        super().__init__({"events": In(ErrorsLayout), "set": Out(ErrorsLayout)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        for name, _ in ErrorsLayout:
            edge = 1
            if name in _LEVEL_EVENTS:
                was = Signal(name=f"{name}_q")
                m.d.sync += was.eq(self.events[name])
                edge = ~was
            m.d.comb += self.set[name].eq(self.events[name] & edge)
        return m


class Interrupt(wiring.Component):
    """The IRQ line (a flip-flop): CTRL.IRQ_EN and (STATUS.DONE or STATUS.ERROR)."""

    def __init__(self) -> None:
        super().__init__({"enable": In(1), "done": In(1), "error": In(1), "irq": Out(1)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.d.sync += self.irq.eq(self.enable & (self.done | self.error))
        return m


class _Core(wiring.Component):
    """Everything the soft reset resets (all of the SoC but the reset strobe itself)."""

    def __init__(self, *, rm: regmap.RegisterMap, fifo_depth: int, sccb_divider: int, registered_bus: bool) -> None:
        self.rm = rm
        self.registered_bus = registered_bus
        self.fifo_depth = fifo_depth
        self.sccb_divider = sccb_divider
        super().__init__({
            "bus": In(BusSignature(addr_width(rm))),
            "irq": Out(1),
            "soft_reset": Out(1),
            **camera_members(rm.build),
        })

    def elaborate(self, platform: object) -> Module:
        # The parts are separate modules on purpose: Amaranth's simulator re-evaluates a module's whole
        # combinational logic whenever any signal it reads changes, so keeping the per-clock logic (framing,
        # counters) apart from the static wiring (configuration) and the bus-driven control keeps the
        # Amaranth backend fast.  In hardware the split changes nothing.
        from .pipeline import LaserLinePipeline
        from .results import ResultsBuffer

        m = Module()
        rm = self.rm
        build, space = rm.build, rm.space
        w, h = build.geometry.max_width, build.geometry.max_height
        m.submodules.decoder = dec = Decoder(addr_width(rm), [
            ("csr", 0, 1 << CSR_ADDR_WIDTH),
            ("results", space.base // 4, space.size // 4),
        ], registered=self.registered_bus)
        wiring.connect(m, wiring.flipped(self.bus), dec.bus)
        m.submodules.csr = bank = CSRBank(rm, constants={rm.fifo_depth.value: self.fifo_depth},
                                          registered=self.registered_bus)
        wiring.connect(m, dec.csr, bank.bus)

        m.submodules.pipeline = pipe = LaserLinePipeline(taps=build.taps, max_width=w, max_height=h,
                                                         windows=build.windows, background=build.background)
        m.submodules.results = res = ResultsBuffer(w, h, build.windows)
        if not build.packets:
            wiring.connect(m, pipe.o, res.i)
        m.submodules.results_window = rwin = ResultsWindow(space, max(len(res.col_addr), len(res.row_addr)),
                                                           res.READ_LATENCY, registered=self.registered_bus)
        wiring.connect(m, dec.results, rwin.bus)
        _read_results(m, rwin, res)

        m.submodules.config = cfg = Module()
        _configure(cfg, bank, pipe.config)

        m.submodules.control = ctl = FrameControl(w, h)
        m.submodules.pixel_port = port = PixelPort(w, h, self.fifo_depth)
        m.submodules.framing = fr = PixelFraming(w, h)
        m.submodules.counters = cnt = Counters(w, h)
        wiring.connect(m, ctl.frame, port.frame, fr.frame, cnt.frame)
        wiring.connect(m, port.o, fr.i)
        if build.camera:
            switched, camera_events = self._camera(m, bank, pipe, fr, res, ctl)
        else:
            wiring.connect(m, fr.o, pipe.i)
            switched, camera_events = 0, 0
        m.d.comb += [
            ctl.start.eq(bank.ctrl.start.strobe), ctl.abort.eq(bank.ctrl.abort.strobe),
            ctl.width.eq(bank.frame_width.data), ctl.height.eq(bank.frame_height.data),
            ctl.done.eq(res.done), ctl.accept.eq(port.accept), ctl.overflow.eq(port.overflow),
            port.we.eq(bank.pixel.strobe), port.data.eq(bank.pixel.data),
            fr.width.eq(bank.frame_width.data),
            cnt.pending.eq(fr.pending), cnt.taken.eq(fr.taken),
            pipe.abort.eq(ctl.pipe_abort | switched),
            bank.busy.eq(ctl.lock),
            bank.status.busy.data.eq(ctl.frame.busy),
            bank.status.done.set.eq(res.done),
            bank.status.done.clr.eq(ctl.armed),
            bank.cycles.data.eq(cnt.cycles), bank.stall_cycles.data.eq(cnt.stalls),
            bank.frame_count.data.eq(res.frame_count),
            bank.fifo_level.data.eq(port.level),
            *(bank.field(f).data.eq(getattr(pipe.errors, f.attr)) for f in rm.pipe_errors),
            self.soft_reset.eq(bank.ctrl.soft_reset.strobe),
        ]

        m.submodules.errors = err = ErrorBlock()
        errors = bank.errors
        m.d.comb += [
            err.events.unmapped.eq(dec.unmapped | bank.unmapped | rwin.unmapped),
            err.events.busy_write.eq(bank.busy_write),
            err.events.bad_value.eq(bank.bad_value),
            err.events.start_busy.eq(ctl.start_busy),
            err.events.bad_config.eq(ctl.bad_config),
            err.events.pixel_idle.eq(port.idle_write),
            err.events.fifo_overflow.eq(port.overflow),
            err.events.framing.eq(pipe.errors.as_value().any()),
            err.events.camera.eq(camera_events),
            pipe.clear_errors.eq(errors.framing.cleared),
        ]
        for name, _ in ErrorsLayout:
            m.d.comb += getattr(errors, name).set.eq(err.set[name])

        m.submodules.interrupt = irq = Interrupt()
        m.d.comb += [
            irq.enable.eq(bank.ctrl.irq_en.data), irq.done.eq(bank.status.done.data), irq.error.eq(errors.any),
            bank.status.error.data.eq(errors.any), bank.status.irq.data.eq(irq.irq), self.irq.eq(irq.irq),
        ]
        return m


    def _camera(self, m: Module, bank: CSRBank, pipe: object, fr: PixelFraming, res: object,
                ctl: FrameControl) -> tuple[Signal, Signal]:
        """The camera input beside the host's pixels: registers, the source select, the SCCB master, and
        (with a packet output) each camera frame's results as a packet.  Returns the source switch pulse
        (the pipeline drops its open frame) and the camera's "any error" level for ERRORS.CAMERA."""
        build = self.rm.build
        w, h = build.geometry.max_width, build.geometry.max_height
        m.submodules.camera = front = CameraFront(max_width=w, max_height=h, background=build.background)
        m.submodules.source = sel = SourceSelect()
        wiring.connect(m, fr.o, sel.host)
        # flip-flops between the camera input's start-of-frame decision and the pipeline's framer, as the host's
        # pixels have (PixelFraming's skid buffer): that path crossed the chip in a camera build (10.8 ns)
        m.submodules.camera_skid = skid = SkidBuffer(PixelLayout)
        wiring.connect(m, front.o, skid.i)
        wiring.connect(m, skid.o, sel.camera)
        wiring.connect(m, sel.o, pipe.i)
        forward_pads(m, self.dvp, front.pads)
        camera_on = sel.active == spec.FrameSource.CAMERA
        ctrl = bank.camera_ctrl
        m.d.comb += [
            sel.select.eq(ctrl.source.data),
            ctl.camera.eq(camera_on),
            front.settings.enable.eq(camera_on), front.settings.format.eq(ctrl.format.data),
            front.settings.swap.eq(ctrl.swap.data), front.settings.laser.eq(ctrl.laser.data),
            front.width.eq(pipe.config.width), front.height.eq(pipe.config.height),
            front.accept.eq(1),  # the pipeline's backpressure decides: a frame it cannot take overflows
            front.clear_errors.eq(bank.errors.camera.cleared),
            self.laser.eq(front.laser),
            bank.camera_status.size_mismatch.data.eq(front.errors.size_mismatch),
            bank.camera_status.overflow.data.eq(front.errors.overflow),
            bank.camera_size.width.data.eq(front.status.width), bank.camera_size.height.data.eq(front.status.height),
            bank.camera_period.data.eq(front.status.period),
            bank.camera_frames.data.eq(front.status.frames), bank.camera_dropped.data.eq(front.status.dropped),
        ]
        if build.background:
            m.d.comb += pipe.background.eq(front.background)

        m.submodules.sccb = sccb = SCCBPort(self.sccb_divider)
        wiring.connect(m, sccb.pads, wiring.flipped(self.sccb))
        cmd, dev = bank.sccb_cmd, bank.sccb_device
        m.d.comb += [
            sccb.go.eq(cmd.go.strobe),
            sccb.cmd.read.eq(cmd.op.data == spec.SCCBOp.READ),
            sccb.cmd.reg.eq(cmd.reg.data), sccb.cmd.data.eq(cmd.data.data),
            sccb.cmd.device.eq(dev.address.data), sccb.cmd.wide.eq(dev.wide.data),
            bank.sccb_status.busy.data.eq(sccb.busy), bank.sccb_status.nack.data.eq(sccb.nack),
            bank.sccb_status.data.data.eq(sccb.data),
        ]
        if build.packets:
            self._packets(m, pipe, res, front, camera_on & ctrl.stream.data)
        return sel.switched, front.errors.as_value().any()

    def _packets(self, m: Module, pipe: object, res: object, front: CameraFront, wanted: object) -> None:
        """The pipeline's results into the results buffer and, for each frame that starts while ``wanted``,
        into a packet as well, decided at the frame's first result so a packet is always a whole frame.

        Between the pipeline and the packetizer sits a queue that holds a whole frame's results (every window,
        both axes), and a frame is streamed only when the queue is empty at its first result: the pipeline
        then never waits for the serial link, so a link slower than the camera loses packets (gaps in the
        frame numbers) but never cuts a frame, and the windows and the IRQ still get every frame."""
        build = self.rm.build
        w, h = build.geometry.max_width, build.geometry.max_height
        m.submodules.packets = rs = ResultsStream(max_width=w, max_height=h, windows=build.windows)
        depth = 1 << (build.windows * (w + h) - 1).bit_length()
        m.submodules.packet_queue = queue = BlockQueue(PacketPositionLayout, depth)
        wiring.connect(m, queue.o, rs.i)
        between = Signal(init=1)  # the next result is a frame's first
        streaming = Signal()  # the frame being read out goes into a packet
        # a result enters the queue a clock after the decision, from flip-flops (the decision would otherwise
        # run on into the queue's counters); the one on its way counts as queued
        entering = Signal(PacketPositionLayout)
        entering_valid = Signal()
        on = Mux(between, wanted & (queue.level == 0) & ~entering_valid, streaming)
        beat = pipe.o.valid & pipe.o.ready
        m.d.sync += [entering_valid.eq(pipe.o.valid & on), entering.pos.eq(pipe.o.payload.pos),
                     entering.last.eq(pipe.o.payload.last)]
        m.d.comb += [
            res.i.payload.eq(pipe.o.payload), res.i.valid.eq(beat),
            queue.i.payload.eq(entering), queue.i.valid.eq(entering_valid),
            pipe.o.ready.eq(1),  # the queue has room for the whole frame
            rs.start.eq(pipe.i.valid & pipe.i.ready & pipe.i.payload.first),
            rs.windows.eq(pipe.config.windows), rs.frame.eq(front.frame), rs.flags.eq(front.flags),
            rs.errors.eq(Cat(pipe.errors.as_value(), front.errors.as_value())),
        ]
        with m.If(beat):
            m.d.sync += [between.eq(pipe.o.payload.last), streaming.eq(on)]
        # flip-flops between the packetizer's byte choice and the board's serial link (its transmit merge and
        # shift register): without them that was the camera build's longest path
        m.submodules.packet_skid = skid = SkidBuffer(PacketByteLayout)
        wiring.connect(m, rs.o, skid.i)
        wiring.connect(m, skid.o, wiring.flipped(self.packets))


def camera_members(build: regmap.BuildParams) -> dict:
    """The ports a camera build adds: ``dvp`` (the sensor's pins, ``pclk`` domain), ``sccb`` (its
    configuration bus), ``laser`` (the MOSFET gate, ``pclk`` domain), and with a packet output ``packets``
    (:data:`~plazer.gateware.packetizer.PacketByteLayout` bytes for the serial link)."""
    members = {}
    if build.camera:
        members |= {"dvp": In(DVPPads), "sccb": Out(SCCBPads), "laser": Out(1)}
    if build.packets:
        members["packets"] = Out(stream.Signature(PacketByteLayout))
    return members


def _read_results(m: Module, rwin: ResultsWindow, res: object) -> None:
    """The results window's (window, axis, index) onto the buffer's column and row read ports."""
    m.d.comb += [
        res.col_window.eq(rwin.window), res.col_addr.eq(rwin.index),
        res.row_window.eq(rwin.window), res.row_addr.eq(rwin.index),
        rwin.data.eq(Mux(rwin.axis, res.row_data, res.col_data)),
    ]


def _configure(m: Module, bank: CSRBank, cfg: object) -> None:
    """The pipeline's configuration from the bank's registers, through one register stage.

    The registers are locked while a frame runs and the pipeline samples its configuration at the frame's
    first pixel, many clocks after the START write, so a copy one clock late changes nothing a frame sees;
    it cuts the register bank off the framer's size and window checks (the WINn edge choice below fed them
    through one long path).
    """
    m.d.sync += [
        cfg.width.eq(bank.frame_width.data),
        cfg.height.eq(bank.frame_height.data),
        cfg.threshold.eq(bank.threshold.data),
        cfg.min_weight.eq(bank.min_weight.data),
        cfg.weights.r.eq(bank.channel_weights.r.data),
        cfg.weights.g.eq(bank.channel_weights.g.data),
        cfg.weights.b.eq(bank.channel_weights.b.data),
        cfg.shift.eq(bank.coef_shift.data),
        cfg.weight_mode.eq(bank.ctrl.weight_mode.data),
        cfg.segment_mode.eq(bank.ctrl.segment_mode.data),
    ]
    for d in range(len(cfg.coef)):
        m.d.sync += cfg.coef[d].eq(bank.field(regmap.COEFS[d].value).data)
    # WINn_X.X1 = 0 (Y1 = 0) is the frame's edge: window 0's reset value is the whole frame of any size
    for n in range(len(cfg.windows)):
        regs = bank.regmap.window_registers(n)
        x, y, axis = (getattr(bank, r.attr) for r in regs)
        win = cfg.windows[n]
        m.d.sync += [
            win.x0.eq(x.x0.data), win.x1.eq(Mux(x.x1.data == 0, bank.frame_width.data, x.x1.data)),
            win.y0.eq(y.y0.data), win.y1.eq(Mux(y.y1.data == 0, bank.frame_height.data, y.y1.data)),
            win.axis.eq(axis.axis.data),
        ]


class PlazerSoC(wiring.Component):
    """The SoC the board tops wrap: one Wishbone subordinate port (word addresses) and one IRQ line.

    ``taps``, ``max_width``, ``max_height`` and ``windows`` are the pipeline's elaboration parameters; they
    choose the register map (:func:`plazer.regmap.for_build`, :attr:`regmap`) and are reported in CAPS and
    PIPE_CAPS; ``fifo_depth`` (words) in FIFO_DEPTH.  The bus is :attr:`addr_width` word-address bits wide,
    as the build's results space needs.  A soft reset (CTRL.SOFT_RESET) resets everything two clocks after
    the write (the write acts a clock after its bus cycle); a bus access in those two clocks is held off,
    never lost.

    ``soft_reset_port``: instead of gating its own reset, the SoC drives ``soft_reset`` (the CTRL.SOFT_RESET
    write strobe) for the board to fold into the SoC's domain reset one clock later, as a flip-flop
    (:class:`~plazer.gateware.boards.ulx3s.ULX3STop`).  The SoC then holds the bus off while its domain
    reset is high.  Why: otherwise every flip-flop's reset is the OR of the domain reset and the soft reset,
    a gate behind two nets that each reach thousands of flip-flops, and at 150 MHz on ECP5 that gate plus
    any local clear (a frame's abort) no longer fits a clock.

    ``registered_bus``: every access is decoded in a clock of its own and answered from flip-flops a clock
    later (a write takes two clocks, a read the same four as without).  For a master that does not need a
    word per clock, such as a serial bridge whose accesses are hundreds of clocks apart (the ULX3S top): the
    bus answer and the CSR bank's write selects then no longer follow the address decode in one clock.
    Without it writes are answered in the clock they are presented, so a master that holds ``stb`` pushes a
    pixel word every clock.
    """

    def __init__(self, *, taps: int = spec.MAX_TAPS, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height, windows: int = spec.DEFAULT_WINDOWS,
                 fifo_depth: int = regmap.FIFO_DEPTH, soft_reset_port: bool = False, camera: bool = False,
                 background: bool = False, packets: bool = False, clk_hz: float = 100e6,
                 registered_bus: bool = False) -> None:
        geometry = spec.Geometry(max_width, max_height)  # ValueError naming the limit
        # ValueError for taps, windows, or a background store / packet output without a camera
        self.regmap = regmap.for_build(geometry, taps, windows, camera=camera, background=background,
                                       packets=packets)
        self.taps = taps
        self.max_width = max_width
        self.max_height = max_height
        self.windows = windows
        self.geometry = geometry
        self.fifo_depth = fifo_depth
        self.soft_reset_port = soft_reset_port
        self.registered_bus = registered_bus
        self.addr_width = addr_width(self.regmap)
        self.build = self.regmap.build  # what the bitstream has: camera, background store, packet output
        # SCL at the SCCB's standard 100 kHz (four quarter periods a bit, plazer.gateware.sccb)
        self.sccb_divider = max(1, round(clk_hz / (4 * SCCB_HZ)))
        members = {"bus": In(BusSignature(self.addr_width)), "irq": Out(1), **camera_members(self.regmap.build)}
        if soft_reset_port:
            members["soft_reset"] = Out(1)
        super().__init__(members)

    def elaborate(self, platform: object) -> Module:
        m = Module()
        core = _Core(rm=self.regmap, fifo_depth=self.fifo_depth, sccb_divider=self.sccb_divider,
                     registered_bus=self.registered_bus)
        if self.soft_reset_port:
            srst = ResetSignal("sync")  # the board's reset flip-flop, high a clock after the strobe
            m.d.comb += self.soft_reset.eq(core.soft_reset)
            m.submodules.core = core
        else:
            srst = Signal()
            m.d.sync += srst.eq(core.soft_reset)
            m.submodules.core = ResetInserter(srst)(core)
        bus = self.bus
        # Held off from the clock the SOFT_RESET write acts (its strobe, a clock after the bus cycle) until
        # the reset is over, so no access lands in a bank about to be reset.  The answer needs no gate: an
        # access the core does not see gets none, and none is in flight (the SOFT_RESET write was the last).
        hold = Signal()
        m.d.comb += [
            hold.eq(srst | core.soft_reset),
            core.bus.cyc.eq(bus.cyc & ~hold),
            core.bus.stb.eq(bus.stb & ~hold),
            core.bus.we.eq(bus.we),
            core.bus.adr.eq(bus.adr),
            core.bus.dat_w.eq(bus.dat_w),
            core.bus.sel.eq(bus.sel),
            bus.dat_r.eq(core.bus.dat_r),
            bus.ack.eq(core.bus.ack),
            bus.err.eq(core.bus.err),
            self.irq.eq(core.irq),
        ]
        if self.build.camera:
            forward_pads(m, self.dvp, core.dvp)
            wiring.connect(m, core.sccb, wiring.flipped(self.sccb))
            m.d.comb += self.laser.eq(core.laser)
        if self.build.packets:
            wiring.connect(m, core.packets, wiring.flipped(self.packets))
        return m
