"""An in-design bus master that pushes a frame's pixel words, for the SoC in Amaranth's simulator.

A Python testbench that drives the bus costs more simulator time per clock than much of the SoC itself
(each ``set``/``tick``/``sample`` is interpreted Python), and the pixel push is nearly every clock of a frame.
:class:`PixelPusher` makes the same bus transactions as :meth:`plazer.device.Transport.push_fifo` (read
FIFO_LEVEL; write as many words as there is room for, back to back with ``stb`` held; again until every word
is in) from a memory inside the design, so the testbench only loads the words, starts it and sleeps until it
is done.  :class:`SharedBus` puts it on the SoC's one bus port beside the testbench.
"""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out
from plazer.gateware.bus import Signature as BusSignature

__all__ = ["PixelPusher", "SharedBus"]


class PixelPusher(wiring.Component):
    """Pushes ``count`` words from :attr:`words` to the pixel port, paced by the FIFO level.

    ``go`` (one clock, with ``count`` > 0, ``data_adr``/``level_adr`` word addresses and ``depth`` set) starts
    it; the first level read is on the bus in that same clock, as when a testbench sets the bus itself.
    ``active`` is high until the last word has been acknowledged or ``stop`` (one clock) ends the push early;
    ``pushed`` and ``polls`` count words and level reads, ``level`` is the last level read.  Words go in from
    index 0: load them with ``ctx.set(pusher.words.data[i], value)``.
    """

    def __init__(self, addr_width: int, capacity: int, depth_bits: int = 16):
        self.words = Memory(shape=32, depth=capacity, init=[])
        super().__init__({
            "bus": Out(BusSignature(addr_width)),
            "go": In(1),
            "stop": In(1),
            "count": In(range(capacity + 1)),
            "data_adr": In(addr_width),
            "level_adr": In(addr_width),
            "depth": In(depth_bits),
            "active": Out(1),
            "pushed": Out(range(capacity + 1)),
            "polls": Out(32),
            "level": Out(32),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.words = self.words
        rd = self.words.read_port(domain="comb")
        bus = self.bus
        running = Signal()
        burst = Signal()  # writing pixel words; else reading FIFO_LEVEL
        left = Signal.like(self.count)  # words not yet acknowledged
        in_burst = Signal.like(self.depth)  # words left in this burst
        run = running | self.go
        left_now = Mux(self.go, self.count, left)
        m.d.comb += [
            self.active.eq(run),
            bus.cyc.eq(run),
            bus.stb.eq(run),
            bus.we.eq(burst),
            bus.sel.eq(0xF),
            bus.adr.eq(Mux(burst, self.data_adr, self.level_adr)),
            rd.addr.eq(self.pushed),
            bus.dat_w.eq(rd.data),
        ]
        with m.If(self.go):
            m.d.sync += [running.eq(1), left.eq(self.count), self.pushed.eq(0)]
        with m.If(run & (bus.ack | bus.err)):
            with m.If(~burst):
                m.d.sync += [self.polls.eq(self.polls + 1), self.level.eq(bus.dat_r)]
                with m.If(bus.dat_r < self.depth):
                    free = self.depth - bus.dat_r[: len(self.depth)]
                    m.d.sync += [burst.eq(1), in_burst.eq(Mux(free < left_now, free, left_now))]
            with m.Else():
                m.d.sync += [self.pushed.eq(self.pushed + 1), left.eq(left - 1), in_burst.eq(in_burst - 1)]
                with m.If((in_burst == 1) | (left == 1)):
                    m.d.sync += burst.eq(0)
                with m.If(left == 1):
                    m.d.sync += running.eq(0)
        with m.If(self.stop):
            m.d.sync += [running.eq(0), burst.eq(0)]
        return m


class SharedBus(wiring.Component):
    """``soc`` (any component with a subordinate ``bus`` and an ``irq``) with ``pusher`` beside the testbench
    on its bus: ``bus`` here is the testbench's port, and the pusher owns the bus while it is ``active``.
    ``clock`` counts clocks, so a testbench that sleeps through the push still knows how long it took."""

    def __init__(self, soc: wiring.Component, pusher: PixelPusher):
        self.soc, self.pusher = soc, pusher
        super().__init__({"bus": In(BusSignature(len(soc.bus.adr))), "irq": Out(1), "clock": Out(64)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.soc = soc = self.soc
        m.submodules.pusher = p = self.pusher
        tb, sb, pb = self.bus, soc.bus, p.bus
        own = p.active
        m.d.comb += [getattr(sb, name).eq(Mux(own, getattr(pb, name), getattr(tb, name)))
                     for name in ("cyc", "stb", "we", "adr", "dat_w", "sel")]
        for name in ("dat_r", "ack", "err"):
            m.d.comb += [getattr(tb, name).eq(getattr(sb, name)), getattr(pb, name).eq(getattr(sb, name))]
        m.d.comb += self.irq.eq(soc.irq)
        m.d.sync += self.clock.eq(self.clock + 1)
        return m
