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
"""


from amaranth import Cat, Const, Module, Mux, Signal, Value
from amaranth.lib import fifo, wiring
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
from .txn import TxnSignature

__all__ = ["UARTRx", "UARTTx", "UARTBridgeCore", "UARTBridge", "crc16_next", "divisor_for"]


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


class UARTRx(wiring.Component):
    """8N1 receiver: ``valid`` pulses for one cycle with ``data``; ``ferr`` when the stop bit was 0."""

    rx: In(1, init=1)
    data: Out(8)
    ferr: Out(1)
    valid: Out(1)

    def __init__(self, divisor: int) -> None:
        self.divisor = divisor
        super().__init__()

    def elaborate(self, platform: object) -> Module:
        m = Module()
        rx = Signal(init=1)
        m.submodules.sync = FFSynchronizer(self.rx, rx, init=1)
        timer = Signal(range(self.divisor * 3 // 2 + 1))
        bit = Signal(range(10))
        shreg = Signal(9)
        m.d.sync += self.valid.eq(0)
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
                            self.data.eq(shreg[1:]),
                            self.ferr.eq(~rx),
                            self.valid.eq(1),
                        ]
                        m.next = "IDLE"
                with m.Else():
                    m.d.sync += timer.eq(timer - 1)
        return m


class UARTTx(wiring.Component):
    """8N1 transmitter with a valid/ready byte input."""

    tx: Out(1, init=1)
    data: In(8)
    valid: In(1)
    ready: Out(1)

    def __init__(self, divisor: int) -> None:
        self.divisor = divisor
        super().__init__()

    def elaborate(self, platform: object) -> Module:
        m = Module()
        timer = Signal(range(self.divisor))
        shreg = Signal(10, init=0x3FF)
        bits = Signal(range(11))
        m.d.comb += [self.tx.eq(shreg[0]), self.ready.eq(bits == 0)]
        with m.If(bits == 0):
            with m.If(self.valid):
                m.d.sync += [
                    shreg.eq(Cat(Const(0, 1), self.data, Const(1, 1))),
                    bits.eq(10),
                    timer.eq(self.divisor - 1),
                ]
        with m.Elif(timer == 0):
            m.d.sync += [shreg.eq(Cat(shreg[1:], Const(1, 1))), bits.eq(bits - 1), timer.eq(self.divisor - 1)]
        with m.Else():
            m.d.sync += timer.eq(timer - 1)
        return m


class UARTBridgeCore(wiring.Component):
    """The protocol engine between byte streams and a :class:`TxnSignature` master port.

    ``rx_*`` take the receiver's bytes (a one-cycle ``rx_valid`` pulse, no backpressure: the line cannot wait),
    ``tx_*`` feed the transmitter.  ``timeout`` is the idle time, in cycles, that ends a truncated frame or a
    discard phase.  ``frame_ok``/``frame_bad`` pulse once per executed/rejected frame (status LEDs, counters).
    """

    def __init__(self, *, timeout: int, fifo_depth: int = 32) -> None:
        if timeout < 2:
            raise ValueError("timeout must be at least 2 cycles")
        self.timeout = timeout
        self.fifo_depth = fifo_depth
        super().__init__({
            "rx_data": In(8), "rx_ferr": In(1), "rx_valid": In(1),
            "tx_data": Out(8), "tx_valid": Out(1), "tx_ready": In(1),
            "frame_ok": Out(1), "frame_bad": Out(1),
            "bus": Out(TxnSignature()),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()

        # ---------------------------------------------------------------- receive FIFO and line-idle timer
        m.submodules.rxq = rxq = fifo.SyncFIFOBuffered(width=9, depth=self.fifo_depth)
        overrun = Signal()
        m.d.comb += [rxq.w_data.eq(Cat(self.rx_data, self.rx_ferr)), rxq.w_en.eq(self.rx_valid)]
        with m.If(self.rx_valid & ~rxq.w_rdy):
            m.d.sync += overrun.eq(1)
        # ``line_idle`` is a flip-flop (one cycle late, harmless against a timeout of thousands of cycles) so
        # that the wide counter compare stays off the parser's next-state logic.
        idle = Signal(range(self.timeout + 1))
        line_idle = Signal()
        with m.If(self.rx_valid):
            m.d.sync += [idle.eq(0), line_idle.eq(0)]
        with m.Elif(idle != self.timeout):
            m.d.sync += idle.eq(idle + 1)
        with m.Else():
            m.d.sync += line_idle.eq(1)

        byte = rxq.r_data[:8]
        ferr = rxq.r_data[8]
        pop = Signal()
        m.d.comb += rxq.r_en.eq(pop)

        # ---------------------------------------------------------------- frame buffer: 2 banks x MAX_WORDS
        # BlockRAM: on ECP5 builds the DP16KD's own output register (2-cycle read), because the unregistered
        # block RAM clock-to-out alone nearly fills a 150 MHz cycle.
        m.submodules.buf = buf = BlockRAM(32, 2 * MAX_WORDS, name="framebuf")

        # ---------------------------------------------------------------- descriptor slot parser -> executor
        d_valid = Signal()
        d_nak = Signal()
        d_status = Signal(8)
        d_cmd = Signal(8)
        d_tag = Signal(8)
        d_count = Signal(8)
        d_addr = Signal(32)
        d_bank = Signal()
        exec_idle = Signal()

        # ---------------------------------------------------------------- counters for the STATUS reply
        frames_ok = Signal(32)
        frames_bad = Signal(16)
        last_bad = Signal(8)

        # ---------------------------------------------------------------- parser
        crc = Signal(16, init=CRC_INIT)
        cmd = Signal(8)
        tag = Signal(8)
        count = Signal(8)
        addr = Signal(32)
        hidx = Signal(3)
        widx = Signal(8)
        bidx = Signal(2)
        word = Signal(24)
        err = Signal(8)
        bank = Signal()
        crc_byte = Signal()
        have = rxq.r_rdy
        crc_upd = crc16_next(crc, byte)
        is_write = (cmd == Cmd.WRITE) | (cmd == Cmd.WRITE_FIXED)
        known = (cmd == Cmd.READ) | is_write | ((cmd == Cmd.STATUS) & (count == 0))

        m.d.comb += [buf.waddr.eq(Cat(widx, bank)), buf.wdata.eq(Cat(word, byte))]
        # registered ``widx == count``: widx only changes every 4th byte, so one cycle late is always in time
        last_word = Signal()
        m.d.sync += last_word.eq(widx == count)
        m.d.sync += [self.frame_ok.eq(0), self.frame_bad.eq(0)]

        def in_frame_checks() -> None:
            """Byte handling shared by the states inside a frame: errors first, then the byte itself."""
            with m.If(have & (overrun | ferr)):
                m.d.sync += [err.eq(Mux(overrun, Status.OVERRUN, Status.FRAMING)), overrun.eq(0)]
                m.next = "DRAIN"
            with m.Elif(~have & line_idle):
                m.d.sync += err.eq(Status.TRUNCATED)
                m.next = "NAK"

        with m.FSM(name="parser"):
            with m.State("IDLE"):
                with m.If(overrun):
                    m.d.sync += [err.eq(Status.OVERRUN), overrun.eq(0), tag.eq(0)]
                    m.next = "DRAIN"
                with m.Elif(have):
                    m.d.comb += pop.eq(1)
                    with m.If((byte == SYNC_REQ) & ~ferr):
                        m.d.sync += [crc.eq(CRC_INIT), hidx.eq(0), tag.eq(0)]
                        m.next = "HEADER"
            with m.State("HEADER"):
                in_frame_checks()
                with m.If(have & ~overrun & ~ferr):
                    m.d.comb += pop.eq(1)
                    m.d.sync += [crc.eq(crc_upd), hidx.eq(hidx + 1)]
                    with m.Switch(hidx):
                        with m.Case(0):
                            m.d.sync += cmd.eq(byte)
                        with m.Case(1):
                            m.d.sync += tag.eq(byte)
                        with m.Case(2):
                            m.d.sync += count.eq(byte)
                        with m.Default():
                            m.d.sync += addr.eq(Cat(addr[8:], byte))
                    with m.If(hidx == 6):
                        m.next = "DECODE"
            with m.State("DECODE"):
                m.d.sync += [widx.eq(0), bidx.eq(0), crc_byte.eq(0)]
                with m.If(~known | (addr[:2] != 0)):
                    m.d.sync += err.eq(Status.BAD_COMMAND)
                    m.next = "DRAIN"
                with m.Elif(is_write):
                    m.next = "DATA"
                with m.Else():
                    m.next = "CRC"
            with m.State("DATA"):
                in_frame_checks()
                with m.If(have & ~overrun & ~ferr):
                    m.d.comb += pop.eq(1)
                    m.d.sync += [crc.eq(crc_upd), bidx.eq(bidx + 1), word.eq(Cat(word[8:], byte))]
                    with m.If(bidx == 3):
                        m.d.comb += buf.we.eq(1)
                        m.d.sync += widx.eq(widx + 1)
                        with m.If(last_word):
                            m.next = "CRC"
            with m.State("CRC"):
                in_frame_checks()
                with m.If(have & ~overrun & ~ferr):
                    m.d.comb += pop.eq(1)
                    m.d.sync += [crc.eq(crc_upd), crc_byte.eq(1)]
                    with m.If(crc_byte):
                        m.next = "CHECK"
            with m.State("CHECK"):
                with m.If(crc != 0):
                    m.d.sync += err.eq(Status.BAD_CRC)
                    m.next = "DRAIN"
                with m.Else():
                    m.next = "COMMIT"
            with m.State("COMMIT"):
                # wait until the executor has finished with the other bank, then hand over this one
                with m.If(exec_idle):
                    m.d.sync += [
                        d_valid.eq(1), d_nak.eq(0), d_cmd.eq(cmd), d_tag.eq(tag), d_count.eq(count),
                        d_addr.eq(addr), d_bank.eq(bank), bank.eq(~bank),
                        frames_ok.eq(frames_ok + 1), self.frame_ok.eq(1),
                    ]
                    m.next = "IDLE"
            with m.State("DRAIN"):
                m.d.comb += pop.eq(have)
                with m.If(overrun):
                    m.d.sync += overrun.eq(0)
                with m.If(~have & line_idle):
                    m.next = "NAK"
            with m.State("NAK"):
                with m.If(exec_idle):
                    m.d.sync += [
                        d_valid.eq(1), d_nak.eq(1), d_status.eq(err), d_tag.eq(tag), d_count.eq(0),
                        frames_bad.eq(frames_bad + (frames_bad != 0xFFFF)), last_bad.eq(err),
                        self.frame_bad.eq(1),
                    ]
                    m.next = "IDLE"

        # ---------------------------------------------------------------- executor and response encoder
        e_nak = Signal()
        e_status = Signal(8)
        e_cmd = Signal(8)
        e_tag = Signal(8)
        e_count = Signal(8)
        e_addr = Signal(32)
        e_bank = Signal()
        e_idx = Signal(8)
        e_flags = Signal(8)
        e_word = Signal(32)
        k = Signal(2)

        # encoder: the executor offers one byte at a time; SYNC restarts the CRC, ``last`` appends it
        o_data = Signal(8)
        o_valid = Signal()
        o_sync = Signal()
        o_last = Signal()
        o_ready = Signal()
        tcrc = Signal(16, init=CRC_INIT)
        with m.FSM(name="encoder"):
            with m.State("PASS"):
                m.d.comb += [self.tx_data.eq(o_data), self.tx_valid.eq(o_valid), o_ready.eq(self.tx_ready)]
                with m.If(o_valid & self.tx_ready):
                    m.d.sync += tcrc.eq(Mux(o_sync, CRC_INIT, crc16_next(tcrc, o_data)))
                    with m.If(o_last):
                        m.next = "CRC_HI"
            with m.State("CRC_HI"):
                m.d.comb += [self.tx_data.eq(tcrc[8:]), self.tx_valid.eq(1)]
                with m.If(self.tx_ready):
                    m.next = "CRC_LO"
            with m.State("CRC_LO"):
                m.d.comb += [self.tx_data.eq(tcrc[:8]), self.tx_valid.eq(1)]
                with m.If(self.tx_ready):
                    m.next = "PASS"

        status_words = [
            Const(BRIDGE_MAGIC, 32),
            Cat(Const(PROTOCOL_VERSION, 8), Const(MAX_WORDS - 1, 8), Const(STATUS_WORDS - 1, 8), Const(0, 8)),
            frames_ok,
            Cat(frames_bad, last_bad, Const(0, 8)),
        ]
        status_word = Signal(32)
        with m.Switch(e_idx[:2]):
            for i, w in enumerate(status_words):
                with m.Case(i):
                    m.d.comb += status_word.eq(w)

        req = self.bus.req
        resp = self.bus.resp
        m.d.comb += buf.raddr.eq(Cat(e_idx, e_bank))
        m.d.comb += exec_idle.eq(0)
        with m.FSM(name="executor"):
            with m.State("IDLE"):
                m.d.comb += exec_idle.eq(~d_valid)
                with m.If(d_valid):
                    m.d.sync += [
                        d_valid.eq(0), e_nak.eq(d_nak), e_status.eq(Mux(d_nak, d_status, Status.OK)),
                        e_cmd.eq(d_cmd), e_tag.eq(d_tag), e_bank.eq(d_bank), e_addr.eq(d_addr),
                        e_count.eq(Mux(d_nak, 0, Mux(d_cmd == Cmd.STATUS, STATUS_WORDS - 1, d_count))),
                        e_idx.eq(0), e_flags.eq(0), k.eq(0),
                    ]
                    with m.If(~d_nak & ((d_cmd == Cmd.WRITE) | (d_cmd == Cmd.WRITE_FIXED))):
                        m.next = "W_READ"
                    with m.Else():
                        m.next = "HEADER"
            # writes: the whole burst goes to the bus first, the acknowledgement follows
            with m.State("W_READ"):
                m.next = "W_READ2"  # block RAM read latency: 2 cycles
            with m.State("W_READ2"):
                m.next = "W_REQ"
            with m.State("W_REQ"):
                m.d.comb += [
                    req.valid.eq(1), req.payload.addr.eq(e_addr), req.payload.we.eq(1),
                    req.payload.data.eq(buf.rdata), req.payload.sel.eq(0xF),
                ]
                with m.If(req.ready):
                    m.next = "W_RESP"
            with m.State("W_RESP"):
                m.d.comb += resp.ready.eq(1)
                with m.If(resp.valid):
                    m.d.sync += [
                        e_flags.eq(e_flags | Mux(resp.payload.err, FLAG_BUS_ERROR, 0)),
                        e_idx.eq(e_idx + 1),
                        e_addr.eq(Mux(e_cmd == Cmd.WRITE, e_addr + 4, e_addr)),
                    ]
                    with m.If(e_idx == e_count):
                        m.next = "HEADER"
                    with m.Else():
                        m.next = "W_READ"
            with m.State("HEADER"):
                m.d.comb += [o_valid.eq(1), o_sync.eq(k == 0)]
                with m.Switch(k):
                    with m.Case(0):
                        m.d.comb += o_data.eq(SYNC_RSP)
                    with m.Case(1):
                        m.d.comb += o_data.eq(e_status)
                    with m.Case(2):
                        m.d.comb += o_data.eq(e_tag)
                    with m.Case(3):
                        m.d.comb += o_data.eq(e_count)
                with m.If(o_ready):
                    m.d.sync += k.eq(k + 1)
                    with m.If(k == 3):
                        with m.If(e_nak | (e_cmd == Cmd.WRITE) | (e_cmd == Cmd.WRITE_FIXED)):
                            m.next = "FLAGS"
                        with m.Elif(e_cmd == Cmd.STATUS):
                            m.next = "S_WORD"
                        with m.Else():
                            m.next = "R_REQ"
            # reads: one bus access per word, each word sent as soon as it arrives
            with m.State("R_REQ"):
                m.d.comb += [
                    req.valid.eq(1), req.payload.addr.eq(e_addr), req.payload.we.eq(0),
                    req.payload.sel.eq(0xF),
                ]
                with m.If(req.ready):
                    m.next = "R_RESP"
            with m.State("R_RESP"):
                m.d.comb += resp.ready.eq(1)
                with m.If(resp.valid):
                    m.d.sync += [
                        e_word.eq(resp.payload.data),
                        e_flags.eq(e_flags | Mux(resp.payload.err, FLAG_BUS_ERROR, 0)),
                        e_addr.eq(e_addr + 4),
                    ]
                    m.next = "SEND"
            with m.State("S_WORD"):
                m.d.sync += e_word.eq(status_word)
                m.next = "SEND"
            with m.State("SEND"):
                m.d.comb += [o_valid.eq(1), o_data.eq(e_word.word_select(k, 8))]
                with m.If(o_ready):
                    m.d.sync += k.eq(k + 1)
                    with m.If(k == 3):
                        m.d.sync += e_idx.eq(e_idx + 1)
                        with m.If(e_idx == e_count):
                            m.next = "FLAGS"
                        with m.Elif(e_cmd == Cmd.STATUS):
                            m.next = "S_WORD"
                        with m.Else():
                            m.next = "R_REQ"
            with m.State("FLAGS"):
                m.d.comb += [o_valid.eq(1), o_data.eq(e_flags), o_last.eq(1)]
                with m.If(o_ready):
                    m.next = "IDLE"
        return m


class UARTBridge(wiring.Component):
    """Receiver + protocol engine + transmitter: the whole bridge on two pins.

    ``timeout_s`` (default 5 ms) is the line-idle time that ends a truncated frame; it must exceed any gap a
    host leaves inside a frame (USB-serial adapters stream a frame written in one call without gaps).
    """

    def __init__(self, *, clk_freq: float, baud: int, timeout_s: float = 5e-3,
                 timeout_cycles: int | None = None, fifo_depth: int = 32) -> None:
        self.clk_freq = clk_freq
        self.baud = baud
        self.divisor = divisor_for(clk_freq, baud)
        self.timeout = timeout_cycles if timeout_cycles is not None else max(2, round(timeout_s * clk_freq))
        if self.timeout < 12 * self.divisor:
            raise ValueError("the idle timeout must be longer than one byte on the line")
        self.fifo_depth = fifo_depth
        super().__init__({
            "rx": In(1, init=1), "tx": Out(1, init=1), "frame_ok": Out(1), "frame_bad": Out(1),
            "bus": Out(TxnSignature()),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.rxphy = rxphy = UARTRx(self.divisor)
        m.submodules.txphy = txphy = UARTTx(self.divisor)
        m.submodules.core = core = UARTBridgeCore(timeout=self.timeout, fifo_depth=self.fifo_depth)
        wiring.connect(m, wiring.flipped(self.bus), core.bus)
        m.d.comb += [
            rxphy.rx.eq(self.rx),
            core.rx_data.eq(rxphy.data), core.rx_ferr.eq(rxphy.ferr), core.rx_valid.eq(rxphy.valid),
            txphy.data.eq(core.tx_data), txphy.valid.eq(core.tx_valid), core.tx_ready.eq(txphy.ready),
            self.tx.eq(txphy.tx),
            self.frame_ok.eq(core.frame_ok), self.frame_bad.eq(core.frame_bad),
        ]
        return m
