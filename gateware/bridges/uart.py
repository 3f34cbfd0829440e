"""UART-to-bus bridge: 8N1 receiver/transmitter and the framed, CRC-checked protocol of
:mod:`plazer.protocol` (byte layout in ``docs/boards.md``).

Why it is shaped this way:

- A frame is executed only after its CRC has been checked, so write data is held in a frame buffer first: a
  bad frame is rejected, never partly executed.  The buffer has two banks (one block RAM), so the next frame
  is received while the previous one is being executed and write bursts can be streamed back to back.
- After any error the receiver discards bytes until the line has been idle for ``timeout`` cycles and only
  then sends its NAK.  A corrupted COUNT byte makes the frame boundary unknowable, and waiting for silence is
  the one resynchronisation rule that never mistakes payload bytes for a new frame; the host, seeing the NAK,
  knows the device is listening again.
- Bus errors do not abort a frame (the SoC defines what an unmapped access does); they are reported in the
  response's FLAGS byte.
- The line gives the bridge 50 clocks per bit at 150 MHz, so it spends clocks for timing: its state machines
  are one-hot (:class:`~plazer.gateware.onehot.OneHotFSM`), decisions on a header, a job or a word count are
  registered a clock before they are needed, and skid buffers sit between the receive queue and the parser
  and between the executor and the encoder, so that no decision runs on from one part into the next.
"""


from amaranth import Cat, Const, Module, Mux, Signal, Value
from amaranth.lib import data, stream, wiring
from amaranth.lib.cdc import FFSynchronizer
from amaranth.lib.wiring import In, Out

from ...protocol import (
    BRIDGE_MAGIC,
    CRC_INIT,
    CRC_POLY,
    FLAG_BUS_ERROR,
    MAX_WORDS,
    PROTOCOL_VERSION,
    STATUS_WORDS,
    SYNC_REQ,
    SYNC_RSP,
    Cmd,
    Status,
)
from ..bram import BlockRAM
from ..onehot import OneHotFSM
from ..stream import Queue, SkidBuffer
from .txn import BurstIssuer, Step, TxnSignature

__all__ = [
    "UARTRx", "UARTTx", "RxQueue", "FrameParser", "Executor", "ResponseEncoder", "UARTBridgeCore", "UARTBridge",
    "crc16_next", "divisor_for", "RxByteLayout", "HeaderLayout", "JobLayout", "TxByteLayout", "StatsLayout",
]


def divisor_for(clk_freq: float, baud: int) -> int:
    """Clock cycles per bit; refuses rates the receiver could not sample reliably (> 2 % error)."""
    div = round(clk_freq / baud)
    if div < 4:
        raise ValueError(f"{clk_freq / 1e6:.1f} MHz is too slow for {baud} baud")
    err = abs(clk_freq / div - baud) / baud
    if err > 0.02:
        raise ValueError(f"{baud} baud from {clk_freq / 1e6:.3f} MHz is off by {err:.1%}")
    return div


def _crc16_taps() -> list[tuple[list[int], list[int]]]:
    """For each CRC output bit: which old-CRC bits and which input-byte bits it is the XOR of.

    Worked out once in Python by running the bit-serial LFSR on sets of symbols, so the gateware gets flat
    XOR equations; unrolling the LFSR as nested expressions instead would make a tree that doubles per bit.
    """
    state = [({i}, set()) for i in range(16)]  # bit i of the register: (crc bits, byte bits)
    for i in range(16):
        if i >= 8:
            state[i][1].symmetric_difference_update({i - 8})
    for _ in range(8):
        top = state[15]
        shifted = [(set(), set())] + [(set(a), set(b)) for a, b in state[:15]]
        for bit in range(16):
            if (CRC_POLY >> bit) & 1:
                shifted[bit][0].symmetric_difference_update(top[0])
                shifted[bit][1].symmetric_difference_update(top[1])
        state = shifted
    return [(sorted(a), sorted(b)) for a, b in state]


_CRC16_TAPS = _crc16_taps()


def crc16_next(crc: Value, byte: Value) -> Value:
    """CRC-16/CCITT-FALSE after one more byte: 16 flat XOR equations, one byte per cycle."""
    bits = []
    for crc_bits, byte_bits in _CRC16_TAPS:
        terms = [crc[i] for i in crc_bits] + [byte[i] for i in byte_bits]
        v = Const(0, 1)
        for t in terms:
            v = v ^ t
        bits.append(v)
    return Cat(*bits)


#: One received byte: ``ferr`` when its stop bit was 0.
RxByteLayout = data.StructLayout({"data": 8, "ferr": 1})

#: A request's header after SYNC, fields in wire order.
HeaderLayout = data.StructLayout({"cmd": 8, "tag": 8, "count": 8, "addr": 32})

#: What the parser hands the executor per frame: a checked request (its data in frame-buffer half ``half``),
#: or a NAK with its STATUS (``header.tag`` is then the tag received, if any).
JobLayout = data.StructLayout({"header": HeaderLayout, "nak": 1, "status": 8, "half": 1})

#: One response byte: ``first`` is the SYNC byte (the CRC starts after it), ``last`` the FLAGS byte (the CRC
#: follows it).
TxByteLayout = data.StructLayout({"data": 8, "first": 1, "last": 1})

#: The bridge's counters, reported by the STATUS command.
StatsLayout = data.StructLayout({"frames_ok": 32, "frames_bad": 16, "last_bad": 8})

_BUF_ADDR_BITS = (2 * MAX_WORDS - 1).bit_length()


class UARTRx(wiring.Component):
    """8N1 receiver: ``o`` carries each byte for one cycle (the line cannot wait: no ``ready``)."""

    def __init__(self, divisor: int) -> None:
        self.divisor = divisor
        super().__init__({"rx": In(1, init=1), "o": Out(stream.Signature(RxByteLayout, always_ready=True))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        rx = Signal(init=1)
        m.submodules.sync = FFSynchronizer(self.rx, rx, init=1)
        timer = Signal(range(self.divisor * 3 // 2 + 1))
        bit = Signal(range(10))
        shreg = Signal(9)
        m.d.sync += self.o.valid.eq(0)
        with m.FSM():
            with m.State("IDLE"):
                with m.If(~rx):
                    # sample the start bit again in its middle, then every bit in its middle
                    m.d.sync += timer.eq(self.divisor // 2 - 1)
                    m.next = "START"
            with m.State("START"):
                with m.If(timer == 0):
                    with m.If(rx):
                        m.next = "IDLE"  # a glitch, not a start bit
                    with m.Else():
                        m.d.sync += [timer.eq(self.divisor - 1), bit.eq(0)]
                        m.next = "BITS"
                with m.Else():
                    m.d.sync += timer.eq(timer - 1)
            with m.State("BITS"):
                with m.If(timer == 0):
                    m.d.sync += [shreg.eq(Cat(shreg[1:], rx)), timer.eq(self.divisor - 1), bit.eq(bit + 1)]
                    with m.If(bit == 8):  # this was the stop bit
                        m.d.sync += [
                            self.o.payload.data.eq(shreg[1:]),
                            self.o.payload.ferr.eq(~rx),
                            self.o.valid.eq(1),
                        ]
                        m.next = "IDLE"
                with m.Else():
                    m.d.sync += timer.eq(timer - 1)
        return m


class UARTTx(wiring.Component):
    """8N1 transmitter taking a byte stream."""

    def __init__(self, divisor: int) -> None:
        self.divisor = divisor
        super().__init__({"tx": Out(1, init=1), "i": In(stream.Signature(8))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        timer = Signal(range(self.divisor))
        shreg = Signal(10, init=0x3FF)
        bits = Signal(range(11))
        m.d.comb += [self.tx.eq(shreg[0]), self.i.ready.eq(bits == 0)]
        with m.If(bits == 0):
            with m.If(self.i.valid):
                m.d.sync += [
                    shreg.eq(Cat(Const(0, 1), self.i.payload, Const(1, 1))),
                    bits.eq(10),
                    timer.eq(self.divisor - 1),
                ]
        with m.Elif(timer == 0):
            m.d.sync += [shreg.eq(Cat(shreg[1:], Const(1, 1))), bits.eq(bits - 1), timer.eq(self.divisor - 1)]
        with m.Else():
            m.d.sync += timer.eq(timer - 1)
        return m


class RxQueue(wiring.Component):
    """The receiver's bytes into a queue, the overrun flag and the line-idle timer.

    A byte that finds the queue full is lost and sets ``overrun`` until the parser clears it (a clear wins
    over a set in the same cycle).  ``idle`` is a flip-flop (one cycle late, harmless against a timeout of
    thousands of cycles) so that the wide counter compare stays off the parser's next-state logic.
    """

    def __init__(self, *, timeout: int, depth: int) -> None:
        if depth <= SkidBuffer.DEPTH:
            raise ValueError(f"the receive queue holds more than {SkidBuffer.DEPTH} bytes")
        self.timeout, self.depth = timeout, depth
        super().__init__({
            "i": In(stream.Signature(RxByteLayout, always_ready=True)),
            "o": Out(stream.Signature(RxByteLayout)),
            "overrun": Out(1), "clear": In(1),
            "idle": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        # The parser's ``ready`` (its state) ends at a skid buffer, so the queue's pop, which enables the queue's
        # read register, pointer and level, is a flip-flop.  The two bytes the skid buffer can hold are taken off
        # the queue's depth: the bytes held before one is lost stay ``depth``.
        m.submodules.queue = queue = Queue(RxByteLayout, self.depth - SkidBuffer.DEPTH)
        m.submodules.skid = skid = SkidBuffer(RxByteLayout)
        m.d.comb += [queue.i.payload.eq(self.i.payload), queue.i.valid.eq(self.i.valid)]
        wiring.connect(m, queue.o, skid.i)
        wiring.connect(m, skid.o, wiring.flipped(self.o))
        with m.If(self.clear):
            m.d.sync += self.overrun.eq(0)
        with m.Elif(self.i.valid & ~queue.i.ready):
            m.d.sync += self.overrun.eq(1)
        quiet = Signal(range(self.timeout + 1))
        with m.If(self.i.valid):
            m.d.sync += [quiet.eq(0), self.idle.eq(0)]
        with m.Elif(quiet != self.timeout):
            m.d.sync += quiet.eq(quiet + 1)
        with m.Else():
            m.d.sync += self.idle.eq(1)
        return m


class FrameParser(wiring.Component):
    """Request bytes -> checked jobs; a write's data into the frame buffer half the parser owns.

    Nothing of a frame reaches the executor before its CRC has been checked.  The buffer has two halves: the
    parser fills one while the executor works from the other, and hands a half over (``job``) only once the
    executor has taken the previous job.  A frame is refused (a NAK job, nothing executed) for a bad CRC, an
    unknown command, an unaligned address, a READ/WRITE whose words would run past 0xFFFFFFFF, a receive
    overrun, a framing error or a line that went idle inside the frame; after an error the parser discards
    bytes until the line is idle (docs/boards.md).
    """

    def __init__(self) -> None:
        super().__init__({
            "i": In(stream.Signature(RxByteLayout)),
            "overrun": In(1), "clear_overrun": Out(1), "idle": In(1),
            "buf_addr": Out(_BUF_ADDR_BITS), "buf_data": Out(32), "buf_we": Out(1),
            "job": Out(stream.Signature(JobLayout)),
            "stats": Out(StatsLayout),
            "frame_ok": Out(1), "frame_bad": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        byte, ferr, have = self.i.payload.data, self.i.payload.ferr, self.i.valid
        hdr = Signal(HeaderLayout)
        crc = Signal(16, init=CRC_INIT)
        hpos = Signal(7)  # one-hot: which header byte comes next (a decision on it is one flip-flop)
        widx = Signal(8)
        bidx = Signal(2)
        word = Signal(32)
        err = Signal(8)
        half = Signal()
        crc_byte = Signal()
        crc_upd = crc16_next(crc, byte)
        stats = self.stats

        # The header's verdict, from the header as registered a clock earlier ("decode" waits that clock): the
        # command compares and the address carry chain then end at flip-flops, not at the next state.
        is_write = (hdr.cmd == Cmd.WRITE) | (hdr.cmd == Cmd.WRITE_FIXED)
        known = (hdr.cmd == Cmd.READ) | is_write | ((hdr.cmd == Cmd.STATUS) & (hdr.count == 0))
        # the last word of an incrementing READ/WRITE is at addr + 4 * count: refused if that passes 2**32
        end = Signal(31)
        m.d.comb += end.eq(hdr.addr[2:] + hdr.count)
        verdict = Signal(data.StructLayout({"bad_command": 1, "bad_range": 1, "write": 1}))
        m.d.sync += [
            verdict.bad_command.eq(~known | (hdr.addr[:2] != 0)),
            verdict.bad_range.eq(((hdr.cmd == Cmd.READ) | (hdr.cmd == Cmd.WRITE)) & end[30]),
            verdict.write.eq(is_write),
        ]

        # A word goes into the frame buffer the clock after its last byte, from flip-flops: the decision on that
        # byte then stays off the block RAM's write enable and the index's.  The next byte may come in that clock
        # and moves ``word`` only at its end.
        m.d.comb += [self.buf_addr.eq(Cat(widx, half)), self.buf_data.eq(word)]
        m.d.sync += self.buf_we.eq(0)
        with m.If(self.buf_we):
            m.d.sync += widx.eq(widx + 1)
        # registered ``widx == count``: widx only changes once per four bytes (a clock after the fourth), so one
        # clock late is always in time
        last_word = Signal()
        m.d.sync += last_word.eq(widx == hdr.count)
        m.d.sync += [self.frame_ok.eq(0), self.frame_bad.eq(0)]

        fsm = OneHotFSM(m, ["idle", "header", "decode", "verdict", "data", "crc", "check", "commit", "drain", "nak"],
                        name="parser")
        # Every state that reads the line takes each byte as it comes, whatever it is, so ``ready`` is those
        # states' flip-flops and ``valid``: a byte that ends a frame in error is dropped with the decision
        # instead of by "drain" a clock later, which drops every byte anyway.
        listening = fsm.ongoing("idle") | fsm.ongoing("header") | fsm.ongoing("data") | fsm.ongoing("crc") | \
            fsm.ongoing("drain")
        m.d.comb += self.i.ready.eq(have & listening)
        # The CRC starts again with each byte "idle" takes and moves on with each byte taken elsewhere: only the
        # bytes after a SYNC reach "check" (any others go to "drain"), so its enable is ``ready`` alone.
        with m.If(self.i.ready):
            m.d.sync += crc.eq(Mux(fsm.ongoing("idle"), CRC_INIT, crc_upd))

        def fail(status: int) -> None:
            m.d.sync += err.eq(status)
            fsm.next = "drain"

        def in_frame_checks() -> None:
            """Byte handling shared by the states inside a frame: errors first, then the byte itself."""
            with m.If(have & (self.overrun | ferr)):
                m.d.comb += self.clear_overrun.eq(1)
                fail(Mux(self.overrun, Status.OVERRUN, Status.FRAMING))
            with m.Elif(~have & self.idle):
                m.d.sync += err.eq(Status.TRUNCATED)
                fsm.next = "nak"

        good_byte = have & ~self.overrun & ~ferr
        with fsm.state("idle"):
            with m.If(self.overrun):
                m.d.comb += self.clear_overrun.eq(1)
                m.d.sync += hdr.tag.eq(0)
                fail(Status.OVERRUN)
            with m.Elif(have):
                with m.If((byte == SYNC_REQ) & ~ferr):
                    m.d.sync += [hpos.eq(1), hdr.tag.eq(0)]
                    fsm.next = "header"
        with fsm.state("header"):
            in_frame_checks()
            with m.If(good_byte):
                # the address is the header's last four bytes: shifted in with every byte, it ends up whole
                m.d.sync += [hpos.eq(hpos << 1), hdr.addr.eq(Cat(hdr.addr[8:], byte))]
                for k, field in enumerate((hdr.cmd, hdr.tag, hdr.count)):
                    with m.If(hpos[k]):
                        m.d.sync += field.eq(byte)
                with m.If(hpos[6]):
                    fsm.next = "decode"
        with fsm.state("decode"):
            fsm.next = "verdict"
        with fsm.state("verdict"):
            m.d.sync += [widx.eq(0), bidx.eq(0), crc_byte.eq(0)]
            with m.If(verdict.bad_command):
                fail(Status.BAD_COMMAND)
            with m.Elif(verdict.bad_range):
                fail(Status.BAD_RANGE)
            with m.Elif(verdict.write):
                fsm.next = "data"
            with m.Else():
                fsm.next = "crc"
        with fsm.state("data"):
            in_frame_checks()
            with m.If(good_byte):
                m.d.sync += [bidx.eq(bidx + 1), word.eq(Cat(word[8:], byte))]
                with m.If(bidx == 3):
                    m.d.sync += self.buf_we.eq(1)
                    with m.If(last_word):
                        fsm.next = "crc"
        with fsm.state("crc"):
            in_frame_checks()
            with m.If(good_byte):
                m.d.sync += crc_byte.eq(1)
                with m.If(crc_byte):
                    fsm.next = "check"
        with fsm.state("check"):
            with m.If(crc != 0):
                fail(Status.BAD_CRC)
            with m.Else():
                fsm.next = "commit"
        # A job's payload is flip-flops only (the header, the NAK state's own flip-flop, the status), so the
        # executor's decisions on the job it takes start at registers.  A NAK job's header is whatever the
        # frame left in it but for its tag; the executor reads only the tag of a NAK.
        m.d.comb += [
            self.job.valid.eq(fsm.ongoing("commit") | fsm.ongoing("nak")),
            self.job.payload.header.eq(hdr), self.job.payload.half.eq(half),
            self.job.payload.nak.eq(fsm.ongoing("nak")), self.job.payload.status.eq(err),
        ]
        with fsm.state("commit"):
            # the executor takes the job once it has finished with the other half
            with m.If(self.job.ready):
                m.d.sync += [half.eq(~half), stats.frames_ok.eq(stats.frames_ok + 1), self.frame_ok.eq(1)]
                fsm.next = "idle"
        with fsm.state("drain"):
            m.d.comb += self.clear_overrun.eq(self.overrun)
            with m.If(~have & self.idle):
                fsm.next = "nak"
        with fsm.state("nak"):
            with m.If(self.job.ready):
                m.d.sync += [
                    stats.frames_bad.eq(stats.frames_bad + (stats.frames_bad != 0xFFFF)),
                    stats.last_bad.eq(err), self.frame_bad.eq(1),
                ]
                fsm.next = "idle"
        return m


class Executor(wiring.Component):
    """Runs each job on the bus (through a :class:`~plazer.gateware.bridges.txn.BurstIssuer`) and sends its
    response, byte by byte, to the encoder.

    Writes go to the bus first, the acknowledgement follows; reads send each word as soon as it arrives.
    Bus errors do not stop a frame: they set FLAGS bit 0.
    """

    def __init__(self) -> None:
        super().__init__({
            "job": In(stream.Signature(JobLayout)),
            "buf_addr": Out(_BUF_ADDR_BITS), "buf_data": In(32),
            "stats": In(StatsLayout),
            "o": Out(stream.Signature(TxByteLayout)),
            "bus": Out(TxnSignature()),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.issuer = issuer = BurstIssuer()
        wiring.connect(m, issuer.txn, wiring.flipped(self.bus))
        burst, wdata, result = issuer.burst, issuer.wdata, issuer.result
        job = Signal(JobLayout)
        hdr = job.header
        # The job's command decoded once, as the job is taken: each later decision on it is one flip-flop.
        # ``no_data``: the response carries no DATA (a NAK, or a write's acknowledgement).
        kind = Signal(data.StructLayout({"write": 1, "fixed": 1, "status": 1, "no_data": 1}))
        status = Signal(8)
        count = Signal(8)  # words - 1 of the response's DATA
        idx = Signal(8)
        # registered ``idx == count``: idx moves once per word sent, four bytes (clocks at least) before the
        # next word's end asks, so one clock late is always in time
        last_idx = Signal()
        m.d.sync += last_idx.eq(idx == count)
        flags = Signal(8)
        k = Signal(2)  # byte of the header / of the word being sent
        out = self.o

        st = self.stats
        status_words = [
            Const(BRIDGE_MAGIC, 32),
            Cat(Const(PROTOCOL_VERSION, 8), Const(MAX_WORDS - 1, 8), Const(STATUS_WORDS - 1, 8), Const(0, 8)),
            st.frames_ok,
            Cat(st.frames_bad, st.last_bad, Const(0, 8)),
        ]
        # The four bytes being sent (the response's header, a read's word from the bus, a STATUS word), lowest
        # first, shifted on as each is taken: the byte offered is flip-flops, not a select by the byte index.
        outgoing = Signal(32)

        m.d.comb += [
            self.buf_addr.eq(Cat(idx, job.half)),
            burst.payload.addr.eq(hdr.addr),
            burst.payload.we.eq(kind.write),
            burst.payload.beats.eq(hdr.count),
            burst.payload.size.eq(2),
            burst.payload.step.eq(Mux(kind.fixed, Step.FIXED, Step.INCR)),
            wdata.payload.data.eq(self.buf_data),
            wdata.payload.sel.eq(0xF),
        ]

        def note(beat: object) -> None:
            m.d.sync += flags.eq(flags | Mux(beat.err, FLAG_BUS_ERROR, 0))

        fsm = OneHotFSM(m, ["idle", "route", "burst", "w_read", "w_read2", "w_data", "w_result", "header", "r_result",
                            "s_word", "send", "flags"], name="executor")
        with fsm.state("idle"):
            m.d.comb += self.job.ready.eq(1)
            with m.If(self.job.valid):
                j = self.job.payload
                cmd = j.header.cmd
                write = ~j.nak & ((cmd == Cmd.WRITE) | (cmd == Cmd.WRITE_FIXED))
                m.d.sync += [
                    job.eq(j), status.eq(Mux(j.nak, j.status, Status.OK)),
                    count.eq(Mux(j.nak, 0, Mux(cmd == Cmd.STATUS, STATUS_WORDS - 1, j.header.count))),
                    kind.write.eq(write), kind.fixed.eq(cmd == Cmd.WRITE_FIXED), kind.status.eq(cmd == Cmd.STATUS),
                    kind.no_data.eq(j.nak | write),
                    idx.eq(0), flags.eq(0), k.eq(0),
                ]
                fsm.next = "route"
        # a clock between taking the job and the first decision on it, which is then a flip-flop's; the
        # response's header goes out from ``outgoing`` whenever it is sent (a write's after the burst)
        with fsm.state("route"):
            m.d.sync += outgoing.eq(Cat(Const(SYNC_RSP, 8), status, hdr.tag, count))
            with m.If(kind.write):
                fsm.next = "burst"
            with m.Else():
                fsm.next = "header"
        # one burst per frame: a write's goes to the bus before the acknowledgement, a read's after the header
        with fsm.state("burst"):
            m.d.comb += burst.valid.eq(1)
            with m.If(burst.ready):
                with m.If(kind.write):
                    fsm.next = "w_read"
                with m.Else():
                    fsm.next = "r_result"
        with fsm.state("w_read"):
            fsm.next = "w_read2"  # block RAM read latency: 2 cycles
        with fsm.state("w_read2"):
            fsm.next = "w_data"
        with fsm.state("w_data"):
            m.d.comb += wdata.valid.eq(1)
            with m.If(wdata.ready):
                fsm.next = "w_result"
        with fsm.state("w_result"):
            m.d.comb += result.ready.eq(1)
            with m.If(result.valid):
                note(result.payload)
                m.d.sync += idx.eq(idx + 1)
                with m.If(result.payload.last):
                    fsm.next = "header"
                with m.Else():
                    fsm.next = "w_read"
        with fsm.state("header"):
            m.d.comb += [out.valid.eq(1), out.payload.data.eq(outgoing[:8]), out.payload.first.eq(k == 0)]
            with m.If(out.ready):
                m.d.sync += [k.eq(k + 1), outgoing.eq(outgoing >> 8)]
                with m.If(k == 3):
                    with m.If(kind.no_data):
                        fsm.next = "flags"
                    with m.Elif(kind.status):
                        fsm.next = "s_word"
                    with m.Else():
                        fsm.next = "burst"
        # reads: one bus access per word, each word sent as soon as it arrives
        with fsm.state("r_result"):
            m.d.comb += result.ready.eq(1)
            # loaded on every clock of the wait, so it holds the answer of the clock it was taken in and the
            # answer's handshake enables none of the 32 flip-flops
            m.d.sync += outgoing.eq(result.payload.data)
            with m.If(result.valid):
                note(result.payload)
                fsm.next = "send"
        with fsm.state("s_word"):
            with m.Switch(idx[:2]):
                for i, w in enumerate(status_words):
                    with m.Case(i):
                        m.d.sync += outgoing.eq(w)
            fsm.next = "send"
        with fsm.state("send"):
            m.d.comb += [out.valid.eq(1), out.payload.data.eq(outgoing[:8])]
            with m.If(out.ready):
                m.d.sync += [k.eq(k + 1), outgoing.eq(outgoing >> 8)]
                with m.If(k == 3):
                    m.d.sync += idx.eq(idx + 1)
                    with m.If(last_idx):
                        fsm.next = "flags"
                    with m.Elif(kind.status):
                        fsm.next = "s_word"
                    with m.Else():
                        fsm.next = "r_result"
        with fsm.state("flags"):
            m.d.comb += [out.valid.eq(1), out.payload.data.eq(flags), out.payload.last.eq(1)]
            with m.If(out.ready):
                fsm.next = "idle"
        return m


class ResponseEncoder(wiring.Component):
    """Response bytes through to the transmitter, with the CRC (over every byte after SYNC) appended after
    the byte marked ``last``; ``end`` is high while a response's final byte is offered."""

    def __init__(self) -> None:
        super().__init__({"i": In(stream.Signature(TxByteLayout)), "o": Out(stream.Signature(8)), "end": Out(1)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        crc = Signal(16, init=CRC_INIT)
        i, o = self.i, self.o
        with m.FSM(name="encoder"):
            with m.State("PASS"):
                m.d.comb += [o.payload.eq(i.payload.data), o.valid.eq(i.valid), i.ready.eq(o.ready)]
                with m.If(i.valid & o.ready):
                    m.d.sync += crc.eq(Mux(i.payload.first, CRC_INIT, crc16_next(crc, i.payload.data)))
                    with m.If(i.payload.last):
                        m.next = "CRC_HI"
            with m.State("CRC_HI"):
                m.d.comb += [o.payload.eq(crc[8:]), o.valid.eq(1)]
                with m.If(o.ready):
                    m.next = "CRC_LO"
            with m.State("CRC_LO"):
                m.d.comb += [o.payload.eq(crc[:8]), o.valid.eq(1), self.end.eq(1)]
                with m.If(o.ready):
                    m.next = "PASS"
        return m


class UARTBridgeCore(wiring.Component):
    """The protocol engine between byte streams and a :class:`TxnSignature` master port:
    receive queue -> frame parser -> (frame buffer) -> executor -> response encoder.

    ``rx`` takes the receiver's bytes (no backpressure: the line cannot wait), ``tx`` feeds the transmitter.
    ``timeout`` is the idle time, in cycles, that ends a truncated frame or a discard phase.
    ``frame_ok``/``frame_bad`` pulse once per executed/rejected frame (status LEDs, counters).
    """

    def __init__(self, *, timeout: int, fifo_depth: int = 32) -> None:
        if timeout < 2:
            raise ValueError("timeout must be at least 2 cycles")
        self.timeout = timeout
        self.fifo_depth = fifo_depth
        super().__init__({
            "rx": In(stream.Signature(RxByteLayout, always_ready=True)),
            "tx": Out(stream.Signature(8)), "tx_end": Out(1),
            "frame_ok": Out(1), "frame_bad": Out(1),
            "bus": Out(TxnSignature()),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.rxq = rxq = RxQueue(timeout=self.timeout, depth=self.fifo_depth)
        m.submodules.parser = parser = FrameParser()
        m.submodules.executor = ex = Executor()
        m.submodules.encoder = enc = ResponseEncoder()
        # BlockRAM: on ECP5 builds the DP16KD's own output register (2-cycle read), because the unregistered
        # block RAM clock-to-out alone nearly fills a 150 MHz cycle.
        m.submodules.buf = buf = BlockRAM(32, 2 * MAX_WORDS, name="framebuf")
        wiring.connect(m, wiring.flipped(self.rx), rxq.i)
        wiring.connect(m, rxq.o, parser.i)
        wiring.connect(m, parser.job, ex.job)
        # Between them a skid buffer: the executor's byte select stays off the encoder's CRC update, and the
        # transmitter's ``ready`` (through the encoder and, in camera builds, the transmit merge) stays off the
        # executor's next state.
        m.submodules.ex_out = ex_out = SkidBuffer(TxByteLayout)
        wiring.connect(m, ex.o, ex_out.i)
        wiring.connect(m, ex_out.o, enc.i)
        wiring.connect(m, enc.o, wiring.flipped(self.tx))
        wiring.connect(m, ex.bus, wiring.flipped(self.bus))
        m.d.comb += [
            parser.overrun.eq(rxq.overrun), rxq.clear.eq(parser.clear_overrun), parser.idle.eq(rxq.idle),
            buf.waddr.eq(parser.buf_addr), buf.wdata.eq(parser.buf_data), buf.we.eq(parser.buf_we),
            buf.raddr.eq(ex.buf_addr), ex.buf_data.eq(buf.rdata),
            ex.stats.eq(parser.stats),
            self.frame_ok.eq(parser.frame_ok), self.frame_bad.eq(parser.frame_bad), self.tx_end.eq(enc.end),
        ]
        return m


class UARTBridge(wiring.Component):
    """Receiver + protocol engine + transmitter: the whole bridge on two pins.

    ``timeout_s`` (default 5 ms) is the line-idle time that ends a truncated frame; it must exceed any gap a
    host leaves inside a frame (USB-serial adapters stream a frame written in one call without gaps).
    With ``packets``, a ``packets`` port takes results packets (:mod:`plazer.packets`) that share the
    transmit line with the replies, never inside one (:class:`~plazer.gateware.bridges.txmux.TxMerge`).
    """

    def __init__(self, *, clk_freq: float, baud: int, timeout_s: float = 5e-3,
                 timeout_cycles: int | None = None, fifo_depth: int = 32, packets: bool = False) -> None:
        self.clk_freq = clk_freq
        self.baud = baud
        self.divisor = divisor_for(clk_freq, baud)
        self.timeout = timeout_cycles if timeout_cycles is not None else max(2, round(timeout_s * clk_freq))
        if self.timeout < 12 * self.divisor:
            raise ValueError("the idle timeout must be longer than one byte on the line")
        self.fifo_depth = fifo_depth
        members = {
            "rx": In(1, init=1), "tx": Out(1, init=1), "frame_ok": Out(1), "frame_bad": Out(1),
            "bus": Out(TxnSignature()),
        }
        if packets:
            from ..packetizer import PacketByteLayout

            members["packets"] = In(stream.Signature(PacketByteLayout))
        super().__init__(members)

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.rxphy = rxphy = UARTRx(self.divisor)
        m.submodules.txphy = txphy = UARTTx(self.divisor)
        m.submodules.core = core = UARTBridgeCore(timeout=self.timeout, fifo_depth=self.fifo_depth)
        wiring.connect(m, wiring.flipped(self.bus), core.bus)
        wiring.connect(m, rxphy.o, core.rx)
        if hasattr(self, "packets"):  # results packets share the line, a whole message at a time
            from .txmux import TxMerge

            m.submodules.merge = merge = TxMerge()
            wiring.connect(m, core.tx, merge.reply)
            wiring.connect(m, wiring.flipped(self.packets), merge.packet)
            wiring.connect(m, merge.o, txphy.i)
            m.d.comb += merge.reply_end.eq(core.tx_end)
        else:
            wiring.connect(m, core.tx, txphy.i)
        m.d.comb += [
            rxphy.rx.eq(self.rx),
            self.tx.eq(txphy.tx),
            self.frame_ok.eq(core.frame_ok), self.frame_bad.eq(core.frame_bad),
        ]
        return m
