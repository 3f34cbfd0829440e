"""The live chain: camera pins in, results packets out, with no host in the data path.

``DVPInput`` (PCLK domain, AsyncFIFO) -> ``LaserLinePipeline`` -> ``ResultsPacketizer``: every frame the
sensor sends comes out as one packet of :mod:`plazer.packets` (every window that is on in ``config.windows``,
announced in its header, with its columns then its rows, in window order), numbered with the sensor frame's
index, stamped with the pipeline clock count at its first result, and carrying the sticky errors of the
pipeline and the camera input (bit order: :data:`plazer.packets.ERROR_BITS`).  Frames the pipeline could not
take show up as the camera input's ``dropped`` count and as gaps in the frame numbers.

The laser strobe (:class:`~plazer.gateware.laser.LaserStrobe`, ``camera.laser``) is part of the chain, so
each frame's packet can say what the laser did (``FLAG_LASER_LIT``).  Built with a background store
(``background=True``, frames up to 640x480) and run in ``ALTERNATE`` laser mode, each unlit frame is kept
and subtracted from the lit frame after it (``FLAG_BACKGROUND_SUBTRACTED``); the first lit frame after the
mode is set has no background yet and is measured as it is.  Unlit frames are sent too: what passes the
threshold without the laser is where glare and lamps would fool a frame without subtraction.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Module
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import packets, spec

from .camera import CameraFront, CameraSettingsLayout, ResultsStream, forward_pads
from .dvp import DVPPads
from .layouts import ConfigLayout
from .packetizer import PacketByteLayout
from .pipeline import LaserLinePipeline

__all__ = ["LiveChain"]

_DEFAULT = spec.DEFAULT_GEOMETRY


class LiveChain(wiring.Component):
    """Ports: ``pads`` (DVP, ``pclk`` domain), ``config`` (the pipeline's, whose width/height are also the
    camera's expected size), ``camera`` (:data:`~plazer.gateware.camera.CameraSettingsLayout`), ``o`` packet
    bytes, ``clear_errors``; ``laser`` (the laser's MOSFET gate, ``pclk`` domain), ``packets`` sent,
    ``dropped`` frames, ``errors`` (sticky)."""

    def __init__(self, *, taps: int = spec.MAX_TAPS, max_width: int = _DEFAULT.max_width,
                 max_height: int = _DEFAULT.max_height, windows: int = spec.DEFAULT_WINDOWS,
                 fifo_depth: int = 64, background: bool = False) -> None:
        if not 1 <= windows <= packets.MAX_PACKET_WINDOWS:
            raise ValueError(f"a live chain has 1..{packets.MAX_PACKET_WINDOWS} windows, not {windows}")
        self.windows, self.background = windows, background
        self.front = CameraFront(max_width=max_width, max_height=max_height, fifo_depth=fifo_depth,
                                 background=background)
        self.dvp = self.front.dvp
        self.pipeline = LaserLinePipeline(taps=taps, max_width=max_width, max_height=max_height, windows=windows,
                                          background=background)
        self.results = ResultsStream(max_width=max_width, max_height=max_height, windows=windows)
        super().__init__({
            "pads": In(DVPPads),
            "config": In(ConfigLayout(taps, max_width, max_height, windows)),
            "camera": In(CameraSettingsLayout),
            "o": Out(stream.Signature(PacketByteLayout)),
            "clear_errors": In(1),
            "laser": Out(1),
            "packets": Out(32),
            "dropped": Out(32),
            "errors": Out(len(packets.ERROR_BITS)),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.front = front = self.front
        m.submodules.pipeline = pipe = self.pipeline
        m.submodules.results = res = self.results
        forward_pads(m, self.pads, front.pads)
        m.d.comb += [
            front.settings.eq(self.camera),
            front.width.eq(self.config.width), front.height.eq(self.config.height),
            front.accept.eq(1),  # the pipeline's own backpressure decides; a frame it cannot take overflows
            pipe.config.eq(self.config),
            front.clear_errors.eq(self.clear_errors), pipe.clear_errors.eq(self.clear_errors),
            self.laser.eq(front.laser),
        ]
        wiring.connect(m, front.o, pipe.i)
        if self.background:
            m.d.comb += pipe.background.eq(front.background)
        m.d.comb += [
            res.i.valid.eq(pipe.o.valid), pipe.o.ready.eq(res.i.ready),
            res.i.payload.pos.eq(pipe.o.payload.pos), res.i.payload.last.eq(pipe.o.payload.last),
            res.start.eq(pipe.i.valid & pipe.i.ready & pipe.i.payload.first),
            res.windows.eq(self.config.windows), res.frame.eq(front.frame), res.flags.eq(front.flags),
            res.errors.eq(self.errors),
            self.errors.eq(Cat(pipe.errors.as_value(), front.errors.as_value())),
            self.dropped.eq(front.status.dropped), self.packets.eq(res.packets),
        ]
        wiring.connect(m, res.o, wiring.flipped(self.o))
        return m
