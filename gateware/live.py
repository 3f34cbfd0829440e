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

from amaranth.hdl import Cat, DomainRenamer, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import packets, spec
from plazer.pixelformat import PixelFormat

from .dvp import DVPInput, DVPPads
from .laser import LaserMode, LaserStrobe
from .layouts import ConfigLayout
from .packetizer import PacketByteLayout, ResultsPacketizer
from .pipeline import LaserLinePipeline

__all__ = ["LiveChain", "LiveCameraLayout"]

_DEFAULT = spec.DEFAULT_GEOMETRY

#: The chain's camera settings: the input on, the sensor's pixel format and byte order, the laser's mode.
LiveCameraLayout = data.StructLayout({"enable": 1, "format": PixelFormat, "swap": 1, "laser": LaserMode})


class LiveChain(wiring.Component):
    """Ports: ``pads`` (DVP, ``pclk`` domain), ``config`` (the pipeline's, whose width/height are also the
    camera's expected size), ``camera`` (:data:`LiveCameraLayout`), ``o`` packet bytes, ``clear_errors``;
    ``laser`` (the laser's MOSFET gate, ``pclk`` domain), ``packets`` sent, ``dropped`` frames, ``errors``
    (sticky)."""

    def __init__(self, *, taps: int = spec.MAX_TAPS, max_width: int = _DEFAULT.max_width,
                 max_height: int = _DEFAULT.max_height, windows: int = spec.DEFAULT_WINDOWS,
                 fifo_depth: int = 64, background: bool = False) -> None:
        if not 1 <= windows <= packets.MAX_PACKET_WINDOWS:
            raise ValueError(f"a live chain has 1..{packets.MAX_PACKET_WINDOWS} windows, not {windows}")
        self.windows, self.background = windows, background
        self.dvp = DVPInput(max_width=max_width, max_height=max_height, fifo_depth=fifo_depth)
        self.pipeline = LaserLinePipeline(taps=taps, max_width=max_width, max_height=max_height, windows=windows,
                                          background=background)
        self.frac_bits = spec.Geometry(max_width, max_height).pos_frac_bits
        super().__init__({
            "pads": In(DVPPads),
            "config": In(ConfigLayout(taps, max_width, max_height, windows)),
            "camera": In(LiveCameraLayout),
            "o": Out(stream.Signature(PacketByteLayout)),
            "clear_errors": In(1),
            "laser": Out(1),
            "packets": Out(32),
            "dropped": Out(32),
            "errors": Out(len(packets.ERROR_BITS)),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.dvp = dvp = self.dvp
        m.submodules.pipeline = pipe = self.pipeline
        m.submodules.packetizer = pk = ResultsPacketizer()
        m.d.comb += [
            dvp.pads.vsync.eq(self.pads.vsync), dvp.pads.href.eq(self.pads.href), dvp.pads.data.eq(self.pads.data),
            dvp.config.enable.eq(self.camera.enable), dvp.config.format.eq(self.camera.format),
            dvp.config.swap.eq(self.camera.swap),
            dvp.config.width.eq(self.config.width), dvp.config.height.eq(self.config.height),
            dvp.accept.eq(1),  # the pipeline's own backpressure decides; a frame it cannot take overflows
            pipe.config.eq(self.config),
            dvp.clear_errors.eq(self.clear_errors), pipe.clear_errors.eq(self.clear_errors),
        ]
        wiring.connect(m, dvp.o, pipe.i)
        flags = self._laser(m, dvp, pipe)
        m.d.comb += [
            pk.i.valid.eq(pipe.o.valid), pipe.o.ready.eq(pk.i.ready),
            pk.i.payload.pos.eq(pipe.o.payload.pos), pk.i.payload.last.eq(pipe.o.payload.last),
        ]
        wiring.connect(m, pk.o, wiring.flipped(self.o))

        clocks = Signal(64)
        m.d.sync += clocks.eq(clocks + 1)
        # The packet's frame number is the sensor frame's index (taken and dropped frames alike count), latched
        # when the frame's first pixel enters the pipeline.  The packetizer reads it at the frame's first
        # result, which comes out within the vertical blanking, before the next frame's first pixel.
        frame_index = Signal(32)
        with m.If(dvp.o.valid & dvp.o.ready & dvp.o.payload.first):
            m.d.sync += frame_index.eq(dvp.frames + dvp.dropped - 1)
        # The header announces the configured windows; the pipeline emits exactly their results in this order.
        for hw, cw in zip(pk.header.windows, self.config.windows):
            m.d.comb += [hw.axis.eq(cw.axis), hw.x0.eq(cw.x0), hw.y0.eq(cw.y0), hw.x1.eq(cw.x1), hw.y1.eq(cw.y1)]
        m.d.comb += [
            pk.header.frame.eq(frame_index), pk.header.timestamp.eq(clocks),
            pk.header.errors.eq(self.errors), pk.header.frac_bits.eq(self.frac_bits), pk.header.flags.eq(flags),
            self.errors.eq(Cat(pipe.errors.as_value(), dvp.errors.as_value())),
            self.dropped.eq(dvp.dropped),
        ]
        with m.If(pk.o.valid & pk.o.ready & pk.o.payload.last):
            m.d.sync += self.packets.eq(self.packets + 1)
        return m

    def _laser(self, m: Module, dvp: DVPInput, pipe: LaserLinePipeline) -> Signal:
        """The strobe, and what the background store does with each frame; the frame's packet flags."""
        m.submodules.laser = strobe = DomainRenamer({"sync": "pclk"})(LaserStrobe())
        m.d.comb += [strobe.vsync.eq(self.pads.vsync), strobe.mode.eq(self.camera.laser),
                     dvp.laser.eq(strobe.state), self.laser.eq(strobe.laser)]
        state = dvp.frame_laser
        mode = Signal(spec.BackgroundMode)
        if self.background:
            stored = Signal()  # an unlit frame of this alternating run is in the store
            m.d.comb += mode.eq(Mux(~state.alternate, spec.BackgroundMode.OFF,
                                    Mux(~state.lit, spec.BackgroundMode.STORE,
                                        Mux(stored, spec.BackgroundMode.SUBTRACT, spec.BackgroundMode.OFF))))
            m.d.comb += pipe.background.eq(mode)
            with m.If(dvp.o.valid & dvp.o.ready & dvp.o.payload.first):
                m.d.sync += stored.eq(state.alternate & (stored | ~state.lit))
        # Latched with the frame's first pixel, read by the packetizer at its first result (as the frame number).
        flags = Signal(8)
        with m.If(dvp.o.valid & dvp.o.ready & dvp.o.payload.first):
            m.d.sync += flags.eq(Mux(state.lit, packets.FLAG_LASER_LIT, 0)
                                 | Mux(mode == spec.BackgroundMode.SUBTRACT, packets.FLAG_BACKGROUND_SUBTRACTED, 0))
        return flags
