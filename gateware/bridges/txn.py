"""The bridges' common master port: one bus transaction per request, exactly one response per request.

Both host bridges (UART, HPS AXI3) issue their accesses through this small request/response pair of streams
instead of driving the SoC bus directly, so each bridge is tested on its own against a simple memory model and
a single adapter (:mod:`plazer.gateware.bridges.adapters`) attaches either to the SoC's internal bus.  Both
run their bursts through one :class:`BurstIssuer`, which walks the addresses and makes the accesses.
"""

from __future__ import annotations

from amaranth import Module, Mux, Signal
from amaranth.lib import data, enum, stream, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from ..onehot import OneHotFSM

ReqLayout = data.StructLayout({
    "addr": 32,  # byte address; the bridges only issue word-aligned ones
    "we": 1,
    "data": 32,
    "sel": 4,  # byte enables of a write (AXI3 WSTRB); reads read the whole word
})

RespLayout = data.StructLayout({
    "data": 32,  # read data (undefined for writes)
    "err": 1,  # the bus answered with an error (unmapped address, ...)
})


class TxnSignature(wiring.Signature):
    """Master side: ``req`` out, ``resp`` in."""

    def __init__(self) -> None:
        super().__init__({
            "req": Out(stream.Signature(ReqLayout)),
            "resp": In(stream.Signature(RespLayout)),
        })


class TxnMemory(wiring.Component):
    """A word memory behind a :class:`TxnSignature` slave port, for tests and as a reference of the contract.

    Addresses at or above ``4 * depth`` answer with ``err`` and read as ``0xBADADD55``, the way an unmapped
    address of the SoC does; ``latency`` idle cycles before each response emulate a slow slave.
    """

    ERR_VALUE = 0xBADADD55

    def __init__(self, depth: int = 64, *, latency: int = 0, init: list[int] | None = None) -> None:
        self.depth = depth
        self.latency = latency
        self.init = init or []
        super().__init__({"bus": In(TxnSignature())})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.mem = mem = Memory(shape=32, depth=self.depth, init=self.init)
        rd = mem.read_port(domain="comb")
        wr = mem.write_port(granularity=8)
        req = self.bus.req.payload
        word = req.addr[2:]
        mapped = word < self.depth
        m.d.comb += [rd.addr.eq(word), wr.addr.eq(word)]
        wait = Signal(range(self.latency + 1))
        with m.FSM():
            with m.State("IDLE"):
                m.d.comb += self.bus.req.ready.eq(1)
                with m.If(self.bus.req.valid):
                    m.d.sync += [
                        self.bus.resp.payload.err.eq(~mapped),
                        self.bus.resp.payload.data.eq(rd.data),
                        wait.eq(self.latency),
                    ]
                    with m.If(~mapped):
                        m.d.sync += self.bus.resp.payload.data.eq(self.ERR_VALUE)
                    with m.If(req.we & mapped):
                        m.d.comb += [wr.data.eq(req.data), wr.en.eq(req.sel)]
                    m.next = "WAIT"
            with m.State("WAIT"):
                with m.If(wait == 0):
                    m.d.comb += self.bus.resp.valid.eq(1)
                    with m.If(self.bus.resp.ready):
                        m.next = "IDLE"
                with m.Else():
                    m.d.sync += wait.eq(wait - 1)
        return m


class Step(enum.Enum, shape=2):
    """How a burst's address moves from beat to beat (the AXI burst types; the UART bridge uses two)."""

    FIXED = 0  # every beat at ``addr`` (a FIFO port)
    INCR = 1  # ``addr``, ``addr + 2**size``, ...
    WRAP = 2  # as INCR, wrapping inside the aligned block of ``(beats + 1) << size`` bytes


BurstLayout = data.StructLayout({
    "addr": 32,  # byte address of the first beat
    "we": 1,
    "beats": 8,  # beats - 1
    "size": 3,  # log2 of the bytes per beat (2: whole words)
    "step": Step,
})

WriteLayout = data.StructLayout({"data": 32, "sel": 4})  # one beat of write data

ResultLayout = data.StructLayout({
    "data": 32,  # read data (undefined for writes)
    "err": 1,  # the bus answered this beat with an error
    "last": 1,  # the burst's last beat
})


class BurstIssuer(wiring.Component):
    """A burst of bus accesses, one at a time: the part both host bridges share.

    ``burst`` takes the burst; a write's access then goes out with the next ``wdata`` beat (passed straight
    through to the master port); every access, read or write, ends in one ``result`` beat (the response,
    passed straight through, with ``last`` on the burst's last one), and the next access starts once the
    result has been taken.  The master port issues word-aligned byte addresses.
    """

    def __init__(self) -> None:
        super().__init__({
            "burst": In(stream.Signature(BurstLayout)),
            "wdata": In(stream.Signature(WriteLayout)),
            "result": Out(stream.Signature(ResultLayout)),
            "txn": Out(TxnSignature()),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        req, resp = self.txn.req, self.txn.resp
        cur = Signal(BurstLayout)  # the burst, ``addr`` moving beat by beat
        beat = Signal(8)

        incr = Signal(32)
        wrap_mask = Signal(32)
        next_addr = Signal(32)
        m.d.comb += [
            incr.eq(cur.addr + (1 << cur.size)),
            wrap_mask.eq(((cur.beats + 1) << cur.size) - 1),
        ]
        with m.Switch(cur.step):
            with m.Case(Step.FIXED):
                m.d.comb += next_addr.eq(cur.addr)
            with m.Case(Step.WRAP):
                m.d.comb += next_addr.eq((cur.addr & ~wrap_mask) | (incr & wrap_mask))
            with m.Default():
                m.d.comb += next_addr.eq(incr)

        # registered ``beat == cur.beats``: beat moves as a result is taken, and "access" lies between that and
        # the next result, so one clock late is always in time
        last = Signal()
        m.d.sync += last.eq(beat == cur.beats)
        m.d.comb += [
            req.payload.addr.eq(cur.addr & ~3),
            req.payload.we.eq(cur.we),
            req.payload.data.eq(self.wdata.payload.data),
            req.payload.sel.eq(Mux(cur.we, self.wdata.payload.sel, 0xF)),
            self.result.payload.data.eq(resp.payload.data),
            self.result.payload.err.eq(resp.payload.err),
            self.result.payload.last.eq(last),
        ]
        # one-hot: the result handshake enables the whole address register
        fsm = OneHotFSM(m, ["idle", "access", "result"], name="issuer")
        with fsm.state("idle"):
            m.d.comb += self.burst.ready.eq(1)
            with m.If(self.burst.valid):
                m.d.sync += [cur.eq(self.burst.payload), beat.eq(0)]
                fsm.next = "access"
        with fsm.state("access"):
            m.d.comb += [req.valid.eq(~cur.we | self.wdata.valid), self.wdata.ready.eq(cur.we & req.ready)]
            with m.If(req.valid & req.ready):
                fsm.next = "result"
        with fsm.state("result"):
            m.d.comb += [self.result.valid.eq(resp.valid), resp.ready.eq(self.result.ready)]
            with m.If(resp.valid & self.result.ready):
                m.d.sync += [beat.eq(beat + 1), cur.addr.eq(next_addr)]
                with m.If(last):
                    fsm.next = "idle"
                with m.Else():
                    fsm.next = "access"
        return m
