"""Results packets in gateware: a finished frame's positions out as the bytes of :mod:`plazer.packets`.

The header's byte order comes from :data:`plazer.packets.HEADER_FIELDS` and
:data:`~plazer.packets.WINDOW_FIELDS`, the CRC from the UART bridge's :func:`crc16_next`, so the bytes are
exactly :func:`plazer.packets.encode_packet`'s (``tests/gateware/test_packetizer.py`` compares them).
One byte per clock when the output is ready (but an idle clock before each CRC); ``o`` is a register; a
window that is off (axis 0) leaves no bytes.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import packets
from plazer.protocol import CRC_INIT

from .bridges.uart import crc16_next
from .onehot import OneHotFSM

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
        # ``o`` is a register, and the CRC takes each byte as it leaves it: the CRC's inputs are all flip-flops
        # (the byte choice, the header's next byte or a position's half, is made a clock before, not in front
        # of the XOR equations).  A CRC byte is therefore chosen only once the register is empty, when every
        # byte it covers has left: one idle clock per CRC, nothing next to the serial link's hundreds of clocks
        # a byte.  The header is latched as its bytes in wire order (each with whether it is left out, and
        # whether it is the last) and shifted out from the front, rather than latched as fields and chosen by
        # a byte index: no wide mux and no counter behind ``o``.  Positions are taken into a register of their
        # own whenever it is free, so ``i.ready`` is a flip-flop and the queue in front ends its paths there.
        m = Module()
        values, skip = self._header_bytes(self.header)
        n = len(values)
        hq = [Signal(8, name=f"hq{k}", reset_less=True) for k in range(n)]
        hskip = [Signal(name=f"hskip{k}", reset_less=True) for k in range(n)]
        hlast = [Signal(name=f"hlast{k}", reset_less=True) for k in range(n)]
        crc = Signal(16, init=CRC_INIT)
        pos = Signal(PacketPositionLayout, reset_less=True)
        pos_valid = Signal()
        o = self.o
        counted = Signal()  # the byte in ``o`` goes into the CRC
        restart = Signal()  # the CRC starts over after the byte in ``o`` (MAGIC, and each CRC's low byte)
        load = Signal()  # ``o`` takes a new byte (or goes empty) this clock
        m.d.comb += [load.eq(~o.valid | o.ready), self.i.ready.eq(~pos_valid)]
        with m.If(self.i.valid & self.i.ready):
            m.d.sync += [pos.eq(self.i.payload), pos_valid.eq(1)]

        with m.If(o.valid & o.ready):
            with m.If(counted):
                m.d.sync += crc.eq(crc16_next(crc, o.payload.data))
            with m.Elif(restart):
                m.d.sync += crc.eq(CRC_INIT)

        fsm = OneHotFSM(m, ["IDLE", "MAGIC0", "MAGIC1", "HEADER", "HCRC_HI", "HCRC_LO", "POS_LO", "POS_HI",
                            "PCRC_HI", "PCRC_LO"], name="packet")
        # (state, byte, when it is sent, whether the CRC takes it, restarts after it, it ends the packet); the
        # byte is chosen by the state flip-flops alone, and ``o`` loads with ``load`` as its only enable
        emits = []

        def emit(state: str, byte: object, when: object = 1, *, count: bool = False, again: bool = False,
                 last: bool = False) -> None:
            emits.append((fsm.ongoing(state), byte, when, count, again, last))

        def any_of(terms: list) -> object:
            v = Const(0, 1)
            for t in terms:
                v = v | t
            return v

        with fsm.state("IDLE"):
            # loaded every idle clock, so the last load is the one where the first position is seen (its
            # enable is then the state alone)
            m.d.sync += [*(q.eq(v) for q, v in zip(hq, values)), *(q.eq(v) for q, v in zip(hskip, skip)),
                         *(q.eq(k == n - 1) for k, q in enumerate(hlast))]
            with m.If(pos_valid):
                fsm.next = "MAGIC0"
        emit("MAGIC0", packets.MAGIC[0], again=True)
        with fsm.state("MAGIC0"), m.If(load):
            fsm.next = "MAGIC1"
        emit("MAGIC1", packets.MAGIC[1], again=True)
        with fsm.state("MAGIC1"), m.If(load):
            fsm.next = "HEADER"
        emit("HEADER", hq[0], ~hskip[0], count=True)
        with fsm.state("HEADER"), m.If(hskip[0] | load):
            m.d.sync += [*(a.eq(b) for a, b in zip(hq, hq[1:])), *(a.eq(b) for a, b in zip(hskip, hskip[1:])),
                         *(a.eq(b) for a, b in zip(hlast, hlast[1:]))]
            with m.If(hlast[0]):
                fsm.next = "HCRC_HI"

        def crc_bytes(hi: str, lo: str, after: str, final: bool) -> None:
            emit(hi, crc[8:16], ~o.valid)  # once every byte before it has left and is in ``crc``
            with fsm.state(hi), m.If(~o.valid):
                fsm.next = lo
            emit(lo, crc[0:8], again=True, last=final)
            with fsm.state(lo), m.If(load):
                fsm.next = after

        crc_bytes("HCRC_HI", "HCRC_LO", "POS_LO", False)  # the positions' CRC starts after the header's
        emit("POS_LO", pos.pos[:8], pos_valid, count=True)
        with fsm.state("POS_LO"), m.If(load & pos_valid):
            fsm.next = "POS_HI"
        emit("POS_HI", pos.pos[8:], count=True)
        with fsm.state("POS_HI"), m.If(load):
            m.d.sync += pos_valid.eq(0)
            with m.If(pos.last):
                fsm.next = "PCRC_HI"
            with m.Else():
                fsm.next = "POS_LO"
        crc_bytes("PCRC_HI", "PCRC_LO", "IDLE", True)

        with m.If(load):
            m.d.sync += [
                o.valid.eq(any_of([st & when for st, _, when, *_ in emits])),
                o.payload.data.eq(any_of([Mux(st, byte, 0) for st, byte, *_ in emits])),
                o.payload.last.eq(any_of([st for st, *_, last in emits if last])),
                counted.eq(any_of([st for st, _, _, count, *_ in emits if count])),
                restart.eq(any_of([st for st, _, _, _, again, _ in emits if again])),
            ]
        return m
