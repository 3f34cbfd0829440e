"""Results packets in gateware: a finished frame's positions out as the bytes of :mod:`plazer.packets`.

The header's byte order comes from :data:`plazer.packets.HEADER_FIELDS` and
:data:`~plazer.packets.WINDOW_FIELDS`, the CRC from the UART bridge's :func:`crc16_next`, so the bytes are
exactly :func:`plazer.packets.encode_packet`'s (``tests/gateware/test_packetizer.py`` compares them).
One byte per clock when the output is ready; a window that is off (axis 0) leaves no bytes.
"""

from __future__ import annotations

from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import packets
from plazer.protocol import CRC_INIT

from .bridges.uart import crc16_next

__all__ = ["PacketWindowLayout", "PacketHeaderLayout", "PacketPositionLayout", "PacketByteLayout",
           "ResultsPacketizer"]

#: One window as the packet announces it; ``axis`` 0 = off (no header, no positions).
PacketWindowLayout = data.StructLayout({"axis": 2, "x0": 16, "y0": 16, "x1": 16, "y1": 16})

#: What the packet says about its frame, sampled when the frame's first position arrives.
PacketHeaderLayout = data.StructLayout({
    "frame": 32, "timestamp": 64, "errors": 16, "frac_bits": 8, "flags": 8,
    "windows": data.ArrayLayout(PacketWindowLayout, packets.MAX_PACKET_WINDOWS),
})

#: One position in packet order (each window's columns, then its rows); ``last`` on the frame's final one.
PacketPositionLayout = data.StructLayout({"pos": 16, "last": 1})

#: One byte on the wire; ``last`` on the packet's final byte (the serial port may switch sources after it).
PacketByteLayout = data.StructLayout({"data": 8, "last": 1})


def _le_bytes(value: object, n: int) -> list:
    """``value`` as ``n`` little-endian bytes (zero-extended)."""
    wide = Cat(value, Const(0, 8 * n))
    return [wide[8 * b:8 * b + 8] for b in range(n)]


class ResultsPacketizer(wiring.Component):
    """Positions in (``i``), packet bytes out (``o``), with ``header`` giving the frame's fields."""

    def __init__(self) -> None:
        super().__init__({
            "header": In(PacketHeaderLayout),
            "i": In(stream.Signature(PacketPositionLayout)),
            "o": Out(stream.Signature(PacketByteLayout)),
        })

    def _header_bytes(self, hdr: data.View) -> tuple[list, list]:
        """Every byte the header can have, in wire order after MAGIC, and whether it is left out."""
        on = [w.axis != 0 for w in hdr.windows]
        count = sum(o.as_unsigned() for o in on)
        fixed = {"version": Const(packets.PACKET_VERSION, 8), "windows": count, "frac_bits": hdr.frac_bits,
                 "flags": hdr.flags, "errors": hdr.errors, "frame": hdr.frame, "timestamp": hdr.timestamp}
        values, skip = [], []
        for name, n in packets.HEADER_FIELDS:
            values += _le_bytes(fixed[name], n)
            skip += [Const(0, 1)] * n
        for k, w in enumerate(hdr.windows):
            fields = {"index": Const(k, 8), "axis": w.axis, "x0": w.x0, "y0": w.y0, "x1": w.x1, "y1": w.y1}
            for name, n in packets.WINDOW_FIELDS:
                values += _le_bytes(fields[name], n)
                skip += [~on[k]] * n
        return values, skip

    def elaborate(self, platform: object) -> Module:
        m = Module()
        hdr = Signal(PacketHeaderLayout)
        values, skip = self._header_bytes(hdr)
        header_bytes = Array(values)
        header_skip = Array(skip)
        idx = Signal(range(max(len(values), len(packets.MAGIC)) + 1))
        crc = Signal(16, init=CRC_INIT)
        o = self.o

        def emit(byte: object, *, counted: bool = True, last: bool = False) -> None:
            m.d.comb += [o.valid.eq(1), o.payload.data.eq(byte), o.payload.last.eq(last)]
            if counted:
                with m.If(o.ready):
                    m.d.sync += crc.eq(crc16_next(crc, byte))

        with m.FSM():
            with m.State("IDLE"):
                with m.If(self.i.valid):
                    m.d.sync += [hdr.eq(self.header), idx.eq(0)]
                    m.next = "MAGIC"
            with m.State("MAGIC"):
                emit(Mux(idx == 0, packets.MAGIC[0], packets.MAGIC[1]), counted=False)
                with m.If(o.ready):
                    m.d.sync += [idx.eq(idx + 1), crc.eq(CRC_INIT)]
                    with m.If(idx == len(packets.MAGIC) - 1):
                        m.d.sync += idx.eq(0)
                        m.next = "HEADER"
            with m.State("HEADER"):
                step = Signal()
                with m.If(header_skip[idx]):
                    m.d.comb += step.eq(1)
                with m.Else():
                    emit(header_bytes[idx])
                    m.d.comb += step.eq(o.ready)
                with m.If(step):
                    m.d.sync += idx.eq(idx + 1)
                    with m.If(idx == len(values) - 1):
                        m.next = "HCRC_HI"
            for hi, lo, after, final in (("HCRC_HI", "HCRC_LO", "POS_LO", False),
                                         ("PCRC_HI", "PCRC_LO", "IDLE", True)):
                with m.State(hi):
                    emit(crc[8:16], counted=False)
                    with m.If(o.ready):
                        m.next = lo
                with m.State(lo):
                    emit(crc[0:8], counted=False, last=final)
                    with m.If(o.ready):
                        m.d.sync += crc.eq(CRC_INIT)  # the positions' CRC starts after the header's
                        m.next = after
            with m.State("POS_LO"):
                m.d.comb += [o.valid.eq(self.i.valid), o.payload.data.eq(self.i.payload.pos[:8])]
                with m.If(self.i.valid & o.ready):
                    m.d.sync += crc.eq(crc16_next(crc, self.i.payload.pos[:8]))
                    m.next = "POS_HI"
            with m.State("POS_HI"):
                emit(self.i.payload.pos[8:])
                m.d.comb += self.i.ready.eq(o.ready)
                with m.If(o.ready):
                    m.next = "POS_LO"
                    with m.If(self.i.payload.last):
                        m.next = "PCRC_HI"
        return m
