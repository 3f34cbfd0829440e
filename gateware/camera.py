"""The camera's side of a pipeline: what the live chain and the SoC both put around a
:class:`~plazer.gateware.pipeline.LaserLinePipeline` fed by a sensor.

- :class:`CameraFront`: the DVP input (:class:`~plazer.gateware.dvp.DVPInput`), the laser strobe
  (:class:`~plazer.gateware.laser.LaserStrobe`) and what each frame carries with it into the pipeline: its
  background-store mode (with ``ALTERNATE`` laser each unlit frame is stored and subtracted from the lit frame
  after it; the first lit frame after the mode is set has no background yet and is measured as it is), its
  packet flags (:data:`plazer.packets.FLAG_LASER_LIT`, ``FLAG_BACKGROUND_SUBTRACTED``) and its sensor frame
  index (taken and dropped frames alike count).
- :class:`ResultsStream`: the pipeline's results as :mod:`plazer.packets` packets, with each frame's header
  (number, timestamp in pipeline clocks, errors, windows, flags) latched when its first pixel entered the
  pipeline (frame number and flags are held by the camera front from then on).  The header is read at the
  frame's first result, which the read-out sends right after the frame's last pixel, so within the sensor's
  vertical blanking and before the next frame's first pixel.

Why the per-frame values are latched at the first pixel rather than read live: the pipeline latches its own
configuration there, so what the packet says about a frame (its windows, whether the laser was lit, whether a
background was taken off) is what the pipeline did with that frame even when a register changes mid-frame.
"""

from __future__ import annotations

from amaranth.hdl import DomainRenamer, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import packets, spec
from plazer.pixelformat import PixelFormat

from .dvp import COUNT_BITS, MEASURE_BITS, PERIOD_BITS, DVPErrorLayout, DVPInput, DVPPads
from .laser import LaserMode, LaserStrobe
from .layouts import PixelLayout, WindowLayout, height_bits, width_bits
from .packetizer import PacketByteLayout, PacketPositionLayout, ResultsPacketizer
from .sccb import SCCBCommandLayout, SCCBMaster, SCCBPads

__all__ = ["CameraSettingsLayout", "CameraStatusLayout", "CameraFront", "ResultsStream", "SCCBPort", "SourceSelect",
           "forward_pads"]

#: The camera settings: the input on, the sensor's pixel format and byte order, the laser's mode.
CameraSettingsLayout = data.StructLayout({"enable": 1, "format": PixelFormat, "swap": 1, "laser": LaserMode})

#: What the camera input measured and counted (:class:`~plazer.gateware.dvp.DVPInput`'s outputs).
CameraStatusLayout = data.StructLayout({
    "width": MEASURE_BITS, "height": MEASURE_BITS, "period": PERIOD_BITS, "frames": COUNT_BITS,
    "dropped": COUNT_BITS,
})

_DEFAULT = spec.DEFAULT_GEOMETRY


def forward_pads(m: Module, outer: object, inner: object) -> None:
    """An outer component's DVP pins onto the part that takes them (both ``In(DVPPads)`` ports, which
    :func:`amaranth.lib.wiring.connect` does not join: neither drives the other)."""
    m.d.comb += [getattr(inner, name).eq(getattr(outer, name)) for name in DVPPads.members]


class CameraFront(wiring.Component):
    """Ports: ``pads`` (DVP, ``pclk`` domain), ``settings`` (:data:`CameraSettingsLayout`), ``width``/``height``
    (the frame size the pipeline is configured for, which the camera's frames are checked against),
    ``accept`` (the pipeline may take a new frame), ``o`` pixels for the pipeline, ``background`` (the store's
    mode for the frame at ``o``), ``flags`` and ``frame`` (of the last frame whose first pixel left ``o``, from
    the clock after), ``laser`` (the MOSFET gate, ``pclk`` domain), ``errors`` (sticky), ``clear_errors``,
    ``status``."""

    def __init__(self, *, max_width: int = _DEFAULT.max_width, max_height: int = _DEFAULT.max_height,
                 fifo_depth: int = 64, background: bool = False) -> None:
        self.background_store = background
        self.dvp = DVPInput(max_width=max_width, max_height=max_height, fifo_depth=fifo_depth)
        super().__init__({
            "pads": In(DVPPads),
            "settings": In(CameraSettingsLayout),
            "width": In(width_bits(max_width)), "height": In(height_bits(max_height)),
            "accept": In(1),
            "o": Out(stream.Signature(PixelLayout)),
            "background": Out(spec.BackgroundMode),
            "flags": Out(8), "frame": Out(32),
            "laser": Out(1),
            "errors": Out(DVPErrorLayout), "clear_errors": In(1),
            "status": Out(CameraStatusLayout),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.dvp = dvp = self.dvp
        m.submodules.laser = strobe = DomainRenamer({"sync": "pclk"})(LaserStrobe())
        forward_pads(m, self.pads, dvp.pads)
        m.d.comb += [
            dvp.config.enable.eq(self.settings.enable), dvp.config.format.eq(self.settings.format),
            dvp.config.swap.eq(self.settings.swap),
            dvp.config.width.eq(self.width), dvp.config.height.eq(self.height),
            dvp.accept.eq(self.accept), dvp.clear_errors.eq(self.clear_errors),
            strobe.vsync.eq(self.pads.vsync), strobe.mode.eq(self.settings.laser),
            dvp.laser.eq(strobe.state), self.laser.eq(strobe.laser),
            self.errors.eq(dvp.errors),
            self.status.width.eq(dvp.width), self.status.height.eq(dvp.height),
            self.status.period.eq(dvp.frame_period), self.status.frames.eq(dvp.frames),
            self.status.dropped.eq(dvp.dropped),
        ]
        wiring.connect(m, dvp.o, wiring.flipped(self.o))

        # What the frame's first pixel leaving ``o`` latches is computed every clock and taken a clock later:
        # ``first`` is the end of the camera input's forwarding decision, too late to enable 40 flip-flops.
        # Nothing reads them sooner (the packet header long after, the store mode only at the next frame).
        state = dvp.frame_laser
        first = Signal()
        m.d.sync += first.eq(self.o.valid & self.o.ready & self.o.payload.first)
        frame, flags = Signal.like(self.frame), Signal.like(self.flags)
        m.d.sync += [
            frame.eq(dvp.frames + dvp.dropped - 1),
            flags.eq(Mux(state.lit, packets.FLAG_LASER_LIT, 0)
                     | Mux(self.background == spec.BackgroundMode.SUBTRACT, packets.FLAG_BACKGROUND_SUBTRACTED, 0)),
        ]
        if self.background_store:
            stored = Signal()  # an unlit frame of this alternating run is in the store
            stores = Signal()  # ``stored`` after the frame at ``o``
            m.d.comb += self.background.eq(
                Mux(~state.alternate, spec.BackgroundMode.OFF,
                    Mux(~state.lit, spec.BackgroundMode.STORE,
                        Mux(stored, spec.BackgroundMode.SUBTRACT, spec.BackgroundMode.OFF))))
            m.d.sync += stores.eq(state.alternate & (stored | ~state.lit))
            with m.If(first):
                m.d.sync += stored.eq(stores)
        with m.If(first):
            m.d.sync += [self.frame.eq(frame), self.flags.eq(flags)]
        return m


class ResultsStream(wiring.Component):
    """Results in (``i``: positions in packet order, ``last`` on a frame's final one), packet bytes out (``o``).

    ``start`` pulses when a frame's first pixel enters the pipeline: ``windows`` (the pipeline's configured
    windows) are latched then for that frame's header; ``frame`` and ``flags`` are the frame's as
    :class:`CameraFront` holds them (from its first pixel until the next frame's), ``errors`` the sticky
    errors now; ``frac_bits`` is the build's.  ``packets`` counts packets sent.  The timestamp is this
    domain's clock count at the frame's first result.
    """

    def __init__(self, *, max_width: int = _DEFAULT.max_width, max_height: int = _DEFAULT.max_height,
                 windows: int = spec.DEFAULT_WINDOWS) -> None:
        if not 1 <= windows <= packets.MAX_PACKET_WINDOWS:
            raise ValueError(f"a results stream has 1..{packets.MAX_PACKET_WINDOWS} windows, not {windows}")
        self.frac_bits = spec.Geometry(max_width, max_height).pos_frac_bits
        super().__init__({
            "i": In(stream.Signature(PacketPositionLayout)),
            "o": Out(stream.Signature(PacketByteLayout)),
            "start": In(1),
            "windows": In(data.ArrayLayout(WindowLayout(max_width, max_height), windows)),
            "frame": In(32), "flags": In(8), "errors": In(len(packets.ERROR_BITS)),
            "packets": Out(32),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.packetizer = pk = ResultsPacketizer()
        wiring.connect(m, wiring.flipped(self.i), pk.i)
        wiring.connect(m, pk.o, wiring.flipped(self.o))
        clocks = Signal(64)
        m.d.sync += clocks.eq(clocks + 1)
        # ``start`` ends a long path (the pipeline's ``ready``) and would enable all the windows' flip-flops:
        # the windows are latched a clock later from a copy of what they were at ``start``, the same values
        # (the header is read at the frame's first result, long after).
        start = Signal()
        at_start = Signal.like(self.windows)
        windows = Signal.like(self.windows)
        m.d.sync += [start.eq(self.start), at_start.eq(self.windows)]
        with m.If(start):
            m.d.sync += windows.eq(at_start)
        # Only the windows that are on are announced; the pipeline emits exactly their results in this order.
        for hw, cw in zip(pk.header.windows, windows):
            m.d.comb += [hw.axis.eq(cw.axis), hw.x0.eq(cw.x0), hw.y0.eq(cw.y0), hw.x1.eq(cw.x1), hw.y1.eq(cw.y1)]
        m.d.comb += [
            pk.header.frame.eq(self.frame), pk.header.timestamp.eq(clocks), pk.header.errors.eq(self.errors),
            pk.header.frac_bits.eq(self.frac_bits), pk.header.flags.eq(self.flags),
        ]
        with m.If(pk.o.valid & pk.o.ready & pk.o.payload.last):
            m.d.sync += self.packets.eq(self.packets + 1)
        return m


class SCCBPort(wiring.Component):
    """The SCCB master behind registers: ``go`` (the SCCB_CMD write's strobe) starts ``cmd`` (ignored while
    ``busy``); ``busy`` from the clock after the write until the result is in, then ``nack`` and ``data`` of
    that access.  ``divider`` as :class:`SCCBMaster`'s."""

    def __init__(self, divider: int) -> None:
        self.master = SCCBMaster(divider=divider)
        super().__init__({
            "go": In(1), "cmd": In(SCCBCommandLayout),
            "busy": Out(1), "nack": Out(1), "data": Out(8),
            "pads": Out(SCCBPads),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.master = sccb = self.master
        wiring.connect(m, sccb.pads, wiring.flipped(self.pads))
        pending = Signal()  # the command waits for the master
        # ``go`` comes in the clock of the register write, whose other fields are stored at the end of it:
        # the command is taken a clock later, when they hold the values written with it.
        go = Signal()
        m.d.sync += go.eq(self.go)
        m.d.comb += [sccb.cmd.valid.eq(pending), sccb.result.ready.eq(1)]
        with m.If(go & ~self.busy):
            m.d.sync += [sccb.cmd.payload.eq(self.cmd), pending.eq(1), self.busy.eq(1)]
        with m.If(sccb.cmd.valid & sccb.cmd.ready):
            m.d.sync += pending.eq(0)
        with m.If(sccb.result.valid):
            m.d.sync += [self.busy.eq(0), self.nack.eq(sccb.result.payload.nack),
                         self.data.eq(sccb.result.payload.data)]
        return m


class SourceSelect(wiring.Component):
    """The pipeline's input: the host's pixels or the camera's (:class:`plazer.spec.FrameSource`).

    ``select`` is the register; it changes only while no host frame is armed (the bank locks it), and the
    change takes effect at once: ``switched`` pulses (from a flip-flop) so the pipeline drops any frame it
    has open.  The source not selected is never taken from, except that the camera's pixels drain (a frame
    the camera input had begun forwarding runs out into nothing instead of stalling its FIFO).
    """

    def __init__(self) -> None:
        super().__init__({
            "select": In(spec.FrameSource),
            "host": In(stream.Signature(PixelLayout)),
            "camera": In(stream.Signature(PixelLayout)),
            "o": Out(stream.Signature(PixelLayout)),
            "active": Out(spec.FrameSource),
            "switched": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.d.sync += [self.active.eq(self.select), self.switched.eq(self.active != self.select)]
        with m.If(self.active == spec.FrameSource.CAMERA):
            wiring.connect(m, wiring.flipped(self.camera), wiring.flipped(self.o))
        with m.Else():
            wiring.connect(m, wiring.flipped(self.host), wiring.flipped(self.o))
            m.d.comb += self.camera.ready.eq(1)
        return m
