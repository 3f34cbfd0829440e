"""Laser strobe: the line laser's enable, switched only at VSYNC so every frame is lit the same throughout.

Runs in the sensor's PCLK domain, where VSYNC is.  ``mode`` (a quasi-static register) is passed through a
synchroniser and takes effect at the next VSYNC rising edge, never inside a frame.  ``ALTERNATE`` lights
every other frame (the first after the mode is set is lit), for laser-off background frames; ``state``
says whether the frame that started at the last VSYNC is lit and whether it is one of an alternating pair
(:data:`LaserStateLayout`), which the camera input hands on with the frame.

The switch happens at the start of vertical blanking.  With a rolling shutter a line's exposure starts
before its readout, so a line whose exposure window crosses that VSYNC sees part of both states: the
exposure must be shorter than the vertical blanking (the OV7670 VGA mode: 30 blank lines, 1.6 ms at
30 frames/s) for alternate frames to be cleanly lit and unlit.
"""

from __future__ import annotations

from amaranth.hdl import Module, Signal
from amaranth.lib import cdc, data, wiring
from amaranth.lib.wiring import In, Out

from plazer.spec import LaserMode

__all__ = ["LaserMode", "LaserStateLayout", "LaserStrobe"]


#: What the laser did during a frame: ``lit``, and ``alternate`` (ALTERNATE mode: lit and unlit frames take
#: turns, so an unlit one is a background for the next lit one).
LaserStateLayout = data.StructLayout({"lit": 1, "alternate": 1})


class LaserStrobe(wiring.Component):
    """``vsync`` (the sensor's pin, registered) in; ``laser`` (the MOSFET gate), ``lit`` and ``state`` out."""

    def __init__(self) -> None:
        super().__init__({"vsync": In(1), "mode": In(LaserMode), "laser": Out(1), "lit": Out(1),
                          "state": Out(LaserStateLayout)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        mode = Signal(LaserMode)
        m.submodules.mode = cdc.FFSynchronizer(self.mode, mode)
        prev = Signal()
        m.d.sync += prev.eq(self.vsync)
        started = Signal()  # ALTERNATE has lit a frame since the mode was last something else
        with m.If(self.vsync & ~prev):
            m.d.sync += self.state.alternate.eq(mode == LaserMode.ALTERNATE)
            with m.Switch(mode):
                with m.Case(LaserMode.ON):
                    m.d.sync += [self.lit.eq(1), started.eq(0)]
                with m.Case(LaserMode.ALTERNATE):
                    m.d.sync += [self.lit.eq(~self.lit | ~started), started.eq(1)]
                with m.Default():
                    m.d.sync += [self.lit.eq(0), started.eq(0)]
        m.d.comb += [self.laser.eq(self.lit), self.state.lit.eq(self.lit)]
        return m
