"""Stream helpers shared by the SoC, the bridges and the testbenches (``amaranth.lib.stream`` valid/ready).

- :class:`Queue`: a small first-word-fall-through FIFO between two streams (flip-flop or LUT-RAM storage).
- :class:`BlockQueue`: the same contract for deep queues, on a block RAM whose read data never reaches the
  output straight from the RAM (ECP5 timing, see the class).
- :class:`AsyncQueue`: ``amaranth.lib.fifo.AsyncFIFO``'s ports and clock crossing with a read side whose
  ``r_rdy`` is a flip-flop and whose pointers take no carry chain behind the read enable (150 MHz on ECP5).
- :class:`SkidBuffer`: a two-entry register slice whose ``i.ready`` is a flip-flop, so a downstream
  combinational ``ready`` stops here instead of running on upstream.
- :func:`put` / :func:`get`: testbench coroutines for Amaranth's simulator.  ``get`` returns the payload
  sampled at the clock edge where the transfer happened (not the value after it, which a plain
  ``ctx.get`` after ``tick`` would read).

Why our own rather than ``amaranth.lib.fifo`` directly: a stream port is one member to ``wiring.connect``
instead of six loose signals, and the block-RAM queue needs a registered read path that ``SyncFIFOBuffered``
does not have.
"""

from __future__ import annotations

from amaranth import Array, Cat, Elaboratable, Module, Mux, ResetSignal, Shape, Signal
from amaranth.hdl import ShapeLike
from amaranth.lib import fifo, stream, wiring
from amaranth.lib.cdc import AsyncFFSynchronizer, FFSynchronizer
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from .bram import BlockRAM

__all__ = ["Queue", "BlockQueue", "AsyncQueue", "SkidBuffer", "put", "get"]


class _QueueBase(wiring.Component):
    """``i`` -> ``o`` in order; ``level``: words accepted on ``i`` and not yet taken from ``o``."""

    def __init__(self, shape: ShapeLike, depth: int) -> None:
        if depth < 1:
            raise ValueError("a queue holds at least one entry")
        self.shape, self.depth = shape, depth
        super().__init__({
            "i": In(stream.Signature(shape)),
            "o": Out(stream.Signature(shape)),
            "level": Out(range(depth + 1)),
        })


class Queue(_QueueBase):
    """``amaranth.lib.fifo.SyncFIFOBuffered`` behind stream ports (its read data is registered)."""

    def elaborate(self, platform: object) -> Module:
        m = Module()
        width = Shape.cast(self.shape).width
        m.submodules.fifo = q = fifo.SyncFIFOBuffered(width=width, depth=self.depth)
        m.d.comb += [
            q.w_data.eq(self.i.payload), q.w_en.eq(self.i.valid), self.i.ready.eq(q.w_rdy),
            self.o.payload.eq(q.r_data), self.o.valid.eq(q.r_rdy), q.r_en.eq(self.o.ready),
            self.level.eq(q.level),
        ]
        return m


class BlockQueue(_QueueBase):
    """Deep queue on a :class:`~plazer.gateware.bram.BlockRAM`, output from flip-flops.

    Why not ``SyncFIFOBuffered``: its read data is the block RAM's read port itself, and on ECP5 the bare
    DP16KD clock-to-out (5.8 ns at speed 6) followed by any logic misses 150 MHz.  Here the RAM reads through
    its output register plus one flip-flop (without it yosys 0.70's abc9 pass hit an internal assertion on
    the full ULX3S design), prefetched into a ring of :attr:`OBUF` flip-flop entries whose oldest is ``o``:
    three reads in flight plus the word being consumed keep one word per clock flowing, and the rest of the
    ring catches what is in flight when the reader stalls.  A ring rather than a shift register because a
    pop then moves one read pointer instead of every entry: the reader's ``o.ready`` (the end of a long
    combinational path in the SoC) reaches a handful of flip-flops, not the enable of every data bit.
    ``level`` counts every word wherever it sits, so ``i.ready``/``level`` mean what they mean for any FIFO
    of ``depth`` words.
    """

    OBUF = 8  # a power of two: the ring pointers wrap by themselves

    def elaborate(self, platform: object) -> Module:
        m = Module()
        d = self.depth
        width = Shape.cast(self.shape).width
        m.submodules.ram = ram = BlockRAM(width, d, name="queue")
        assert ram.READ_LATENCY == 2
        produce = Signal(range(d))
        consume = Signal(range(d))
        in_ram = Signal(range(d + 1))  # written, read not yet issued
        v1, v2, v3 = Signal(), Signal(), Signal()  # a read issued 1 / 2 / 3 clocks ago (rd_q holds it at v3)
        # Data registers are not reset (``count`` says which entries hold words): fewer loads on the reset.
        rd_q = Signal(width, reset_less=True)  # ram.rdata one clock later
        ob = [Signal(width, name=f"ob{i}", reset_less=True) for i in range(self.OBUF)]
        head = Signal(range(self.OBUF))  # the oldest entry (``o``)
        tail = Signal(range(self.OBUF))  # where the next arriving word lands
        count = Signal(range(self.OBUF + 1))  # entries held
        do_w = Signal()
        do_r = Signal()
        issue = Signal()
        held = Signal(range(self.OBUF + 4))  # entries held or on their way
        full = Signal()  # ``level == depth``, as a register: ``i.ready`` (and a writer's overflow) from a flip-flop
        # Whether to issue a read is decided from two flip-flops, each next value chosen by this clock's write,
        # read and issue between compares made on registers (no counter and compare in front of the RAM's
        # read address): ``stored`` is ``in_ram != 0``, ``room`` is ``held < OBUF``.
        stored = Signal()
        room = Signal(init=1)
        m.d.comb += [
            self.i.ready.eq(~full),
            do_w.eq(self.i.valid & self.i.ready),
            self.o.valid.eq(count != 0),
            self.o.payload.eq(Array(ob)[head]),
            do_r.eq(self.o.ready & self.o.valid),
            held.eq(count + v1 + v2 + v3),
            issue.eq(stored & room),
            ram.waddr.eq(produce), ram.wdata.eq(self.i.payload), ram.we.eq(do_w),
            ram.raddr.eq(consume),
        ]

        def wrap(ptr: Signal) -> object:
            return Mux(ptr == d - 1, 0, ptr + 1)

        with m.If(do_w):
            m.d.sync += produce.eq(wrap(produce))
        with m.If(issue):
            m.d.sync += consume.eq(wrap(consume))
        with m.If(do_w & ~do_r):
            m.d.sync += full.eq(self.level == d - 1)
        with m.Elif(do_r & ~do_w):
            m.d.sync += full.eq(0)
        m.d.sync += [
            in_ram.eq(_step(in_ram, do_w, issue)),
            self.level.eq(_step(self.level, do_w, do_r)),
            v1.eq(issue),
            v2.eq(v1),
            v3.eq(v2),
            rd_q.eq(ram.rdata),
            count.eq(_step(count, v3, do_r)),
            stored.eq(do_w | (in_ram > 1) | ((in_ram == 1) & ~issue)),
            # held + issue - do_r < OBUF
            room.eq(Mux(issue & ~do_r, held < self.OBUF - 1,
                        Mux(do_r & ~issue, held < self.OBUF + 1, held < self.OBUF))),
        ]
        with m.If(do_r):
            m.d.sync += head.eq(head + 1)
        with m.If(v3):
            m.d.sync += tail.eq(tail + 1)
            for i, entry in enumerate(ob):
                with m.If(tail == i):
                    m.d.sync += entry.eq(rd_q)
        return m


def _step(counter: Signal, up: object, down: object) -> object:
    """``counter + up - down`` with the late ``up``/``down`` choosing between values computed from the
    register (rather than entering an adder's carry chain at its first bit)."""
    return Mux(up & ~down, counter + 1, Mux(down & ~up, counter - 1, counter))


def _gray(value: object) -> object:
    return value ^ value[1:]


def _binary(gray: Signal) -> object:
    return Cat(*(gray[i:].xor() for i in range(len(gray))))


class AsyncQueue(Elaboratable):
    """``width`` x ``depth`` (a power of two) words from ``w_domain`` to ``r_domain``: the ports of
    ``amaranth.lib.fifo.AsyncFIFO`` (``w_data``/``w_en``/``w_rdy``, ``r_data``/``r_en``/``r_rdy``; ``r_data``
    is the word at the head while ``r_rdy``), its Gray-coded pointers, synchronisers and write-domain reset.

    Why not ``AsyncFIFO`` itself: its ``r_rdy`` is a compare of the synchronised write pointer with the read
    pointer, the read enable ANDed with it runs into an adder and Gray encoder in front of the read pointer and
    the block RAM's read address, and yosys maps the storage to a block RAM whose unregistered clock-to-out
    (5.6 ns at speed 6) leaves no room for the reader's first gate.  Here ``r_rdy`` is a flip-flop (one clock
    later in seeing a word: the write pointer only grows, so a late view is a safe one), the read pointer's
    next value and its Gray code wait in registers, so a read only moves registers, and the storage is read
    asynchronously at the read pointer (LUT RAM, its data steady from the write two synchroniser clocks before
    the pointer shows it).  ``r_level``/``w_level`` are not provided.
    """

    def __init__(self, *, width: int, depth: int, w_domain: str, r_domain: str = "sync") -> None:
        if depth < 2 or depth & (depth - 1):
            raise ValueError(f"an asynchronous queue's depth is a power of two of at least 2, not {depth}")
        self.width, self.depth = width, depth
        self._w_domain, self._r_domain = w_domain, r_domain
        self.w_data, self.w_en, self.w_rdy = Signal(width), Signal(), Signal()
        self.r_data, self.r_en, self.r_rdy = Signal(width), Signal(), Signal()

    def elaborate(self, platform: object) -> Module:
        m = Module()
        w, r = m.d[self._w_domain], m.d[self._r_domain]
        bits = (self.depth - 1).bit_length() + 1

        # Write side: AsyncFIFO's.
        do_write = self.w_en & self.w_rdy
        produce_w_bin, produce_w_gry = Signal(bits), Signal(bits)
        produce_w_nxt = Signal(bits)
        consume_w_gry = Signal(bits)
        m.d.comb += produce_w_nxt.eq(produce_w_bin + do_write)
        w += [produce_w_bin.eq(produce_w_nxt), produce_w_gry.eq(_gray(produce_w_nxt))]
        m.d.comb += self.w_rdy.eq(~((produce_w_gry[-1] != consume_w_gry[-1])
                                    & (produce_w_gry[-2] != consume_w_gry[-2])
                                    & (produce_w_gry[:-2] == consume_w_gry[:-2])))
        m.submodules.storage = storage = Memory(shape=self.width, depth=self.depth, init=[])
        wp = storage.write_port(domain=self._w_domain)
        m.d.comb += [wp.addr.eq(produce_w_bin[:-1]), wp.data.eq(self.w_data), wp.en.eq(do_write)]

        # Read side.  The pointers are reset only through the write domain's reset (as AsyncFIFO's, so a
        # reset of the read domain alone loses nothing and breaks no Gray code invariant).
        consume_bin, consume_gry = Signal(bits, reset_less=True), Signal(bits, reset_less=True)
        # the pointer after one more read, and its Gray code
        next_bin, next_gry = Signal(bits, init=1, reset_less=True), Signal(bits, init=1, reset_less=True)
        produce_r_gry = Signal(bits)
        nonempty = Signal()
        stale = Signal(reset_less=True)  # the read pointer was just set from the write pointer: next_* follow
        r_rst = Signal()
        m.submodules.produce_cdc = FFSynchronizer(produce_w_gry, produce_r_gry, o_domain=self._r_domain)
        m.submodules.consume_cdc = FFSynchronizer(consume_gry, consume_w_gry, o_domain=self._w_domain)
        m.submodules.rst_cdc = AsyncFFSynchronizer(ResetSignal(self._w_domain, allow_reset_less=True), r_rst,
                                                   o_domain=self._r_domain)
        rp = storage.read_port(domain="comb")
        do_read = self.r_en & self.r_rdy
        m.d.comb += [rp.addr.eq(consume_bin[:-1]), self.r_data.eq(rp.data),
                     self.r_rdy.eq(nonempty & ~r_rst & ~stale)]
        r += stale.eq(r_rst)
        with m.If(r_rst):
            r += [consume_bin.eq(_binary(produce_r_gry)), consume_gry.eq(produce_r_gry), nonempty.eq(0)]
        with m.Else():
            with m.If(do_read | stale):
                after = (Mux(stale, consume_bin, next_bin) + 1)[:bits]
                r += [next_bin.eq(after), next_gry.eq(_gray(after))]
            with m.If(do_read):
                r += [consume_bin.eq(next_bin), consume_gry.eq(next_gry)]
            # whether a word is left after this clock's read, from compares made on registers
            r += nonempty.eq(Mux(do_read, next_gry != produce_r_gry, consume_gry != produce_r_gry))
        return m


class SkidBuffer(wiring.Component):
    """Register slice: ``o.valid``/``o.payload`` and ``i.ready`` are flip-flops, full rate, no bubbles.

    The second entry catches the beat that was accepted while ``o.ready`` fell; ``i.ready`` is "that entry is
    free", so nothing combinational crosses from ``o.ready`` to ``i.ready``.  Clear it with a
    ``ResetInserter`` (both entries empty one clock later).
    """

    DEPTH = 2  # beats it holds when ``o`` stalls: a queue in front of it holds that many fewer for the same total

    def __init__(self, shape: ShapeLike) -> None:
        self.shape = shape
        super().__init__({"i": In(stream.Signature(shape)), "o": Out(stream.Signature(shape))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        skid_v = Signal()
        skid_d = Signal.like(self.i.payload, reset_less=True)  # only ``skid_v`` says whether it holds a beat
        take = self.i.valid & self.i.ready
        m.d.comb += self.i.ready.eq(~skid_v)
        # The second entry copies the input in every clock it is free, so whether it is needed (``o.ready``
        # low, the end of the reader's logic) decides only ``skid_v``, not the enable of every payload bit.
        with m.If(~skid_v):
            m.d.sync += skid_d.eq(self.i.payload)
        with m.If(~self.o.valid | self.o.ready):
            with m.If(skid_v):
                m.d.sync += [self.o.payload.eq(skid_d), self.o.valid.eq(1), skid_v.eq(0)]
            with m.Else():
                m.d.sync += [self.o.payload.eq(self.i.payload), self.o.valid.eq(take)]
        with m.Elif(take):
            m.d.sync += skid_v.eq(1)
        return m


def _always_ready(port: object) -> bool:
    return port.signature.always_ready if hasattr(port, "signature") else False


async def put(ctx: object, port: object, payload: object) -> None:
    """Testbench: offer ``payload`` on ``port`` (a stream the testbench drives) until it is taken."""
    ctx.set(port.payload, payload)
    ctx.set(port.valid, 1)
    # A loop of plain ticks rather than ``tick().until()``: a background testbench left waiting when the
    # simulation ends is then closed quietly (``until`` runs an async generator that cannot be).
    while True:
        _, _, ready = await ctx.tick().sample(port.ready)
        if ready:
            break
    ctx.set(port.valid, 0)


async def get(ctx: object, port: object) -> object:
    """Testbench: take one beat from ``port`` (a stream the testbench reads); its payload at the transfer."""
    if not _always_ready(port):
        ctx.set(port.ready, 1)
    while True:
        _, _, valid, payload = await ctx.tick().sample(port.valid, port.payload)
        if valid:
            break
    if not _always_ready(port):
        ctx.set(port.ready, 0)
    return payload
