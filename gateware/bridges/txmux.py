"""The device-to-host byte stream shared by register replies and results packets.

Both are whole messages that the host tells apart by their first byte (:mod:`plazer.packets`), so the
only rule is never to start one inside the other: :class:`TxMerge` gives the line to whichever message is
waiting when it is free, replies first (they are short and a host waits on each), and keeps it until that
message's last byte is sent.
"""

from __future__ import annotations

from amaranth import Module, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from ..packetizer import PacketByteLayout

__all__ = ["TxMerge"]


class TxMerge(wiring.Component):
    """``reply`` bytes (``reply_end`` high with a reply's last byte) and ``packet`` bytes (``last``) in, ``o`` out."""

    def __init__(self) -> None:
        super().__init__({
            "reply": In(stream.Signature(8)), "reply_end": In(1),
            "packet": In(stream.Signature(PacketByteLayout)),
            "o": Out(stream.Signature(8)),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        reply, packet, o = self.reply, self.packet, self.o
        in_reply, in_packet = Signal(), Signal()
        give_reply = in_reply | (~in_packet & reply.valid)
        give_packet = in_packet | (~in_reply & ~reply.valid)
        # ``reply.ready`` without ``reply.valid`` in it (equal to ``give_reply & o.ready`` whenever a reply byte
        # is offered, and nothing moves when none is): the reply's valid and ready then do not chain through here
        # and back into the encoder.
        m.d.comb += reply.ready.eq(~in_packet & o.ready)
        with m.If(give_reply):
            m.d.comb += [o.payload.eq(reply.payload), o.valid.eq(reply.valid)]
            with m.If(reply.valid & o.ready):
                m.d.sync += in_reply.eq(~self.reply_end)
        with m.Elif(give_packet):
            m.d.comb += [o.payload.eq(packet.payload.data), o.valid.eq(packet.valid), packet.ready.eq(o.ready)]
            with m.If(packet.valid & o.ready):
                m.d.sync += in_packet.eq(~packet.payload.last)
        return m
