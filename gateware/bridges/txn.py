"""The bridges' common master port: one bus transaction per request, exactly one response per request.

Both host bridges (UART, HPS AXI3) issue their accesses through this small request/response pair of streams
instead of driving the SoC bus directly, so each bridge is tested on its own against a simple memory model and
a single adapter (:mod:`plazer.gateware.bridges.adapters`) attaches either to the SoC's internal bus.
"""

from __future__ import annotations

from amaranth import Module, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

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
