"""Attach a bridge's :class:`~plazer.gateware.bridges.txn.TxnSignature` master port to the SoC's Wishbone bus.

One transaction at a time: the request is registered, ``cyc``/``stb`` stay high until the subordinate answers
with ``ack`` or ``err`` (the SoC answers every access in bounded time, docs/architecture.md), then the
response is offered.  A byte address outside the SoC's window is answered with ``err`` and
:data:`plazer.regmap.UNMAPPED_VALUE` without a bus cycle, so the window never aliases.
"""

from __future__ import annotations

from amaranth import Module, Signal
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
        m = Module()
        req, resp, bus = self.txn.req, self.txn.resp, self.bus
        outside = Signal()
        m.d.comb += outside.eq(req.payload.addr[2 + self.addr_width:] != 0)
        with m.FSM():
            with m.State("IDLE"):
                m.d.comb += req.ready.eq(1)
                with m.If(req.valid):
                    m.d.sync += [
                        bus.adr.eq(req.payload.addr[2:2 + self.addr_width]),
                        bus.we.eq(req.payload.we),
                        bus.dat_w.eq(req.payload.data),
                        bus.sel.eq(req.payload.sel),
                    ]
                    with m.If(outside):
                        m.d.sync += [resp.payload.data.eq(UNMAPPED_VALUE), resp.payload.err.eq(1)]
                        m.next = "RESP"
                    with m.Else():
                        m.next = "BUS"
            with m.State("BUS"):
                m.d.comb += [bus.cyc.eq(1), bus.stb.eq(1)]
                with m.If(bus.ack | bus.err):
                    m.d.sync += [resp.payload.data.eq(bus.dat_r), resp.payload.err.eq(bus.err)]
                    m.next = "RESP"
            with m.State("RESP"):
                m.d.comb += resp.valid.eq(1)
                with m.If(resp.ready):
                    m.next = "IDLE"
        return m
