"""Attach a bridge's :class:`~plazer.gateware.bridges.txn.TxnSignature` master port to the SoC's Wishbone bus.

One transaction at a time: the request is registered, ``cyc``/``stb`` stay high until the subordinate answers
with ``ack`` or ``err`` (the SoC answers every access in bounded time, docs/architecture.md), then the
response is offered.  A byte address outside the SoC's window is answered with ``err`` and
:data:`plazer.regmap.UNMAPPED_VALUE` without a bus cycle, so the window never aliases.
"""

from __future__ import annotations

from amaranth import Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ...regmap import UNMAPPED_VALUE
from ..bus import Signature as WishboneSignature
from .txn import TxnSignature

__all__ = ["TxnToWishbone"]


class TxnToWishbone(wiring.Component):
    def __init__(self, addr_width: int) -> None:
        self.addr_width = addr_width
        super().__init__({"txn": In(TxnSignature()), "bus": Out(WishboneSignature(addr_width))})

    def elaborate(self, platform: object) -> Module:
        # Timing: the subordinate may answer in the same cycle (docs/architecture.md), so the read-data path
        # runs from these registers through the SoC's decoder and read mux back into ``rdata`` within one
        # clock.  Nothing of ours sits on it: cyc/stb/adr are flip-flops, ``rdata`` loads every cycle of the
        # access without an enable that depends on ``ack``, and the unmapped-value mux is after ``rdata``.
        m = Module()
        req, resp, bus = self.txn.req, self.txn.resp, self.bus
        busy = Signal()
        outside = Signal()
        rdata = Signal(32)
        rerr = Signal()
        m.d.comb += [bus.cyc.eq(busy), bus.stb.eq(busy)]
        with m.FSM():
            with m.State("IDLE"):
                m.d.comb += req.ready.eq(1)
                with m.If(req.valid):
                    beyond = req.payload.addr[2 + self.addr_width:] != 0
                    m.d.sync += [
                        bus.adr.eq(req.payload.addr[2:2 + self.addr_width]),
                        bus.we.eq(req.payload.we),
                        bus.dat_w.eq(req.payload.data),
                        bus.sel.eq(req.payload.sel),
                        outside.eq(beyond),
                        busy.eq(~beyond),
                    ]
                    with m.If(beyond):
                        m.next = "RESP"
                    with m.Else():
                        m.next = "BUS"
            with m.State("BUS"):
                m.d.sync += [rdata.eq(bus.dat_r), rerr.eq(bus.err)]
                with m.If(bus.ack | bus.err):
                    m.d.sync += busy.eq(0)
                    m.next = "RESP"
            with m.State("RESP"):
                m.d.comb += [
                    resp.valid.eq(1),
                    resp.payload.data.eq(Mux(outside, UNMAPPED_VALUE, rdata)),
                    resp.payload.err.eq(outside | rerr),
                ]
                with m.If(resp.ready):
                    m.next = "IDLE"
        return m
