"""Wishbone B4 classic (32-bit data, 8-bit granularity, word addresses) and its address decoder.

Why classic and these timing rules (docs/architecture.md has the full contract):

- Classic Wishbone is the smallest standard bus that every bridge here (UART, AXI3 from the DE1-SoC's HPS, the
  simulation harness) can master in a few lines, and it needs no ID/reorder logic.
- Subordinates may terminate a cycle in the same clock it is presented (asynchronous ``ack``/``err``, allowed
  by B4 classic).  The CSR bank does that for writes, so a master that keeps ``stb`` high writes one word per
  clock: that is what lets the pixel port feed the pipeline at its full rate of one pixel per clock.
- ``err`` terminates an access to an unmapped address: reads return :data:`plazer.regmap.UNMAPPED_VALUE`,
  writes are dropped, and the SoC's sticky ``ERRORS.UNMAPPED`` is set.  A master that treats ``err`` like
  ``ack`` still gets a defined value; every access ends in bounded time, the bus cannot hang.
"""

from __future__ import annotations

from amaranth import Cat, Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ...regmap import UNMAPPED_VALUE

__all__ = ["Signature", "Decoder", "UnmappedResponder", "RegisterSlice"]


class Signature(wiring.Signature):
    """Initiator view of one Wishbone B4 classic port (``adr`` is a word address)."""

    def __init__(self, addr_width: int, data_width: int = 32) -> None:
        self.addr_width = addr_width
        self.data_width = data_width
        super().__init__({
            "cyc": Out(1),
            "stb": Out(1),
            "we": Out(1),
            "adr": Out(addr_width),
            "dat_w": Out(data_width),
            "sel": Out(data_width // 8),
            "dat_r": In(data_width),
            "ack": In(1),
            "err": In(1),
        })

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Signature) and other.addr_width == self.addr_width
                and other.data_width == self.data_width)

    def __hash__(self) -> int:
        return hash((Signature, self.addr_width, self.data_width))

    def __repr__(self) -> str:
        return f"wishbone.Signature(addr_width={self.addr_width}, data_width={self.data_width})"


class UnmappedResponder(wiring.Component):
    """Terminates every access with ``err``, reads :data:`UNMAPPED_VALUE`: in the cycle it arrives, or with
    ``registered`` from a flip-flop a clock later (``hit`` pulses with the answer)."""

    def __init__(self, addr_width: int, *, registered: bool = False) -> None:
        self.registered = registered
        super().__init__({"bus": In(Signature(addr_width)), "hit": Out(1)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        req = self.bus.cyc & self.bus.stb
        hit = req
        if self.registered:
            hit = Signal()
            m.d.sync += hit.eq(req & ~hit)
        m.d.comb += [
            self.bus.err.eq(hit),
            self.bus.dat_r.eq(UNMAPPED_VALUE),
            self.hit.eq(hit),
        ]
        return m


class Decoder(wiring.Component):
    """Routes one initiator to subordinate windows by address; everything else goes to the unmapped responder.

    ``regions`` is ``[(name, base, size)]`` in words; ``size`` a power of two and ``base`` aligned to it, so a
    window is selected by comparing the high address bits only.  Each subordinate sees the offset inside its
    window.  ``unmapped`` pulses for each access that hit no window (with its ``err``: at once, or with
    ``registered`` a clock later).  A subordinate answers only an access it is selected for, so the answer is
    the OR of theirs: no multiplexer by the address on ``ack`` and ``err``.
    """

    def __init__(self, addr_width: int, regions: list[tuple[str, int, int]], *, registered: bool = False) -> None:
        self.addr_width = addr_width
        self.registered = registered
        self.regions = []
        members = {"bus": In(Signature(addr_width)), "unmapped": Out(1)}
        for name, base, size in regions:
            bits = (size - 1).bit_length()
            if size != 1 << bits or base % size or base + size > 1 << addr_width:
                raise ValueError(f"region {name}: base {base:#x} size {size:#x} not aligned in {addr_width} bits")
            self.regions.append((name, base, size, bits))
            members[name] = Out(Signature(bits))
        super().__init__(members)

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.unmapped = unm = UnmappedResponder(self.addr_width, registered=self.registered)
        bus = self.bus
        any_sel = Signal()
        sels = []
        for name, base, _size, bits in self.regions:
            sub = getattr(self, name)
            sel = Signal(name=f"sel_{name}")
            m.d.comb += sel.eq(bus.adr[bits:] == base >> bits)
            sels.append((sel, sub))
            m.d.comb += [
                sub.cyc.eq(bus.cyc & sel),
                sub.stb.eq(bus.stb & sel),
                sub.we.eq(bus.we),
                sub.adr.eq(bus.adr[:bits]),
                sub.dat_w.eq(bus.dat_w),
                sub.sel.eq(bus.sel),
            ]
        m.d.comb += any_sel.eq(Cat(*(sel for sel, _ in sels)).any() if sels else 0)
        m.d.comb += [
            unm.bus.cyc.eq(bus.cyc & ~any_sel),
            unm.bus.stb.eq(bus.stb & ~any_sel),
            unm.bus.we.eq(bus.we),
            unm.bus.adr.eq(bus.adr),
            self.unmapped.eq(unm.hit),
        ]
        subs = [sub for _, sub in sels]
        m.d.comb += [
            bus.ack.eq(Cat(sub.ack for sub in subs).any() if subs else 0),
            bus.err.eq(Cat(unm.bus.err, *(sub.err for sub in subs)).any()),
        ]
        with m.If(~any_sel):
            m.d.comb += bus.dat_r.eq(unm.bus.dat_r)
        for sel, sub in sels:
            with m.If(sel):
                m.d.comb += bus.dat_r.eq(sub.dat_r)
        return m



class RegisterSlice(wiring.Component):
    """Flip-flops on every signal between an initiator (``i``) and a subordinate (``o``), for a long route.

    An access goes out a clock after the initiator presents it and its answer (``ack`` or ``err`` with
    ``dat_r``) comes back a clock after the subordinate gives it; in the clock that answer is seen the
    initiator still holds its request, so it is not taken again.  Each access costs two clocks more, which a
    serial bridge (hundreds of clocks a byte) never notices, and the route from the initiator's flip-flops to
    the subordinate's address decode and value checks is split in two: on a camera build nextpnr placed the
    UART adapter far enough from the CSR bank that the write data's route alone took 5.5 ns.
    """

    def __init__(self, addr_width: int) -> None:
        self.addr_width = addr_width
        super().__init__({"i": In(Signature(addr_width)), "o": Out(Signature(addr_width))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        i, o = self.i, self.o
        answered = Signal()  # the answer is on ``i`` this clock: the initiator's request is the old one
        # The read data is taken every clock: it counts only in the clock ``ack`` says so, and without an
        # enable its 32 flip-flops stay off the answer's decode (the subordinate's ``ack`` and ``err`` come
        # from its address decode in the same clock).
        m.d.sync += [i.ack.eq(0), i.err.eq(0), answered.eq(0), i.dat_r.eq(o.dat_r)]
        with m.If(o.stb):
            with m.If(o.ack | o.err):
                m.d.sync += [o.cyc.eq(0), o.stb.eq(0), i.ack.eq(o.ack), i.err.eq(o.err), answered.eq(1)]
        with m.Elif(i.cyc & i.stb & ~answered):
            m.d.sync += [o.cyc.eq(1), o.stb.eq(1), o.we.eq(i.we), o.adr.eq(i.adr), o.dat_w.eq(i.dat_w),
                         o.sel.eq(i.sel)]
        return m
