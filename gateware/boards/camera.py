"""The camera side of a board top: a DVP sensor on header pins, configured at power-up, its results packets out.

:class:`CameraBlock` holds what every board with a camera needs, so the ULX3S and DE1-SoC tops differ only in
their pins and clocks:

- the ``pclk`` clock domain, clocked by the sensor's PCLK pin and constrained at the fastest PCLK of any of
  the sensor's modes (:mod:`plazer.sensors`), so every mode the host may pick later is inside the timing
  the build was checked for;
- :class:`~plazer.gateware.live.LiveChain` (DVP capture, pipeline, packetizer), programmed at build time with
  the default pipeline configuration (:class:`plazer.model.Config`) over the sensor's default mode;
- :class:`SCCBInitPlayer` and :class:`~plazer.gateware.sccb.SCCBMaster`: the default mode's register table
  (the same table :func:`plazer.sensors.configure` sends) played once after reset, so the board streams
  results from power-up with nothing but a UART reader attached;
- the live chain's laser strobe, always on (the MOSFET gate pin).

The SoC behind the bridge is untouched: its host-fed frames keep working next to the camera.
"""

from __future__ import annotations

from collections.abc import Mapping

from amaranth import ClockDomain, ClockSignal, Elaboratable, Module, ResetSignal, Signal
from amaranth.build import Attrs, Pins, PinsN, Resource, Subsignal
from amaranth.lib import data, memory, wiring
from amaranth.lib.cdc import ResetSynchronizer

from plazer import sensors

from ..laser import LaserMode
from ..live import LiveChain
from ..sccb import SCCBMaster

__all__ = ["CAMERAS", "camera_resource", "largest_frame", "fastest_pclk_hz", "SCCBInitPlayer",
           "CameraBlock"]

CAMERAS = tuple(sensors.SENSORS)
SCCB_HZ = 100e3  # the SCCB's standard rate (OmniVision SCCB specification)


def camera_resource(pins: dict[str, str], conn: tuple[str, int], attrs: Attrs) -> Resource:
    """The ``camera`` resource from a map of signal name to connector pin (``d0``..``d7``, ``pclk``, ``href``,
    ``vsync``, ``xclk``, ``sioc``, ``siod``, ``reset_n``, ``pwdn``, ``laser``)."""
    def pin(name: str, direction: str) -> Pins:
        return Pins(pins[name], dir=direction, conn=conn)

    return Resource(
        "camera", 0,
        Subsignal("data", Pins(" ".join(pins[f"d{i}"] for i in range(8)), dir="i", conn=conn)),
        Subsignal("pclk", pin("pclk", "i")), Subsignal("href", pin("href", "i")),
        Subsignal("vsync", pin("vsync", "i")), Subsignal("xclk", pin("xclk", "o")),
        Subsignal("sioc", pin("sioc", "oe")), Subsignal("siod", pin("siod", "io")),
        Subsignal("reset", PinsN(pins["reset_n"], dir="o", conn=conn)), Subsignal("pwdn", pin("pwdn", "o")),
        Subsignal("laser", pin("laser", "o")),
        attrs,
    )


def largest_frame(sensor: sensors.Sensor) -> tuple[int, int]:
    """The widest and tallest pipeline frame of the sensor's modes: the size the pipeline is built for."""
    return (max(m.frame[0] for m in sensor.modes.values()), max(m.frame[1] for m in sensor.modes.values()))


def fastest_pclk_hz(sensor: sensors.Sensor) -> float:
    """The PCLK the capture domain is constrained at: the fastest of the sensor's modes."""
    return max(m.pclk_hz for m in sensor.modes.values())


#: One step of an init table: a register write, or (``delay``) a pause of ``data`` milliseconds.
InitStepLayout = data.StructLayout({"delay": 1, "reg": 16, "data": 8})


class SCCBInitPlayer(wiring.Component):
    """Plays a sensor's register table into an :class:`SCCBMaster` once after reset.

    ``done`` rises after the last step; ``failed`` is sticky when any write went unanswered (no sensor, no
    XCLK, wrong address): the table still runs to its end so a late-powered sensor is not left half set.
    """

    def __init__(self, sensor: sensors.Sensor, table: tuple, clk_hz: float) -> None:
        self.sensor = sensor
        self.steps = [{"delay": 1, "reg": 0, "data": ms} if reg < 0 else {"delay": 0, "reg": reg, "data": ms}
                      for reg, ms in table]
        self.ms_clocks = round(clk_hz / 1e3)
        self.sccb = SCCBMaster(divider=max(1, round(clk_hz / (4 * SCCB_HZ))))
        super().__init__({"done": wiring.Out(1), "failed": wiring.Out(1)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.sccb = sccb = self.sccb
        m.submodules.rom = rom = memory.Memory(shape=InitStepLayout, depth=len(self.steps), init=self.steps)
        rd = rom.read_port(domain="comb")
        index = Signal(range(len(self.steps) + 1))
        step = rd.data
        wait = Signal(range(256 * self.ms_clocks))
        m.d.comb += [rd.addr.eq(index), sccb.result.ready.eq(1)]
        cmd = sccb.cmd.payload
        m.d.comb += [cmd.read.eq(0), cmd.wide.eq(self.sensor.wide), cmd.device.eq(self.sensor.device),
                     cmd.reg.eq(step.reg), cmd.data.eq(step.data)]
        with m.FSM(name="init"):
            with m.State("STEP"):
                with m.If(index == len(self.steps)):
                    m.next = "DONE"
                with m.Elif(step.delay):
                    m.d.sync += wait.eq(step.data * self.ms_clocks)
                    m.next = "WAIT"
                with m.Else():
                    m.d.comb += sccb.cmd.valid.eq(1)
                    with m.If(sccb.cmd.ready):
                        m.next = "RESULT"
            with m.State("RESULT"):
                with m.If(sccb.result.valid):
                    m.d.sync += index.eq(index + 1)
                    with m.If(sccb.result.payload.nack):
                        m.d.sync += self.failed.eq(1)
                    m.next = "STEP"
            with m.State("WAIT"):
                with m.If(wait == 0):
                    m.d.sync += index.eq(index + 1)
                    m.next = "STEP"
                with m.Else():
                    m.d.sync += wait.eq(wait - 1)
            with m.State("DONE"):
                m.d.comb += self.done.eq(1)
        return m


class CameraBlock(Elaboratable):
    """The camera on ``pins`` (the :func:`camera_resource`), clocked from ``sync`` at ``clk_hz``.

    ``xclk`` is the sensor clock the board made (a PLL output or a divider) at ``xclk_hz``; ``packets`` (the
    live chain's byte stream, :data:`~plazer.gateware.packetizer.PacketByteLayout`) goes to the board's serial
    link.
    """

    def __init__(self, camera: str, *, taps: int, clk_hz: float, config: Mapping[str, object],
                 xclk_hz: float = sensors.XCLK_HZ) -> None:
        self.sensor = sensors.sensor(camera)
        self.config = config  # the pipeline's configuration value, fixed at build time (no register reaches it)
        self.mode = self.sensor.default_mode
        self.taps = taps
        self.clk_hz = clk_hz
        self.max_width, self.max_height = largest_frame(self.sensor)
        self.pclk_hz = fastest_pclk_hz(self.sensor) * xclk_hz / sensors.XCLK_HZ  # PCLK scales with XCLK
        self.chain = LiveChain(taps=taps, max_width=self.max_width, max_height=self.max_height)
        self.packets = self.chain.o
        self.xclk = Signal()
        self.init_done = Signal()
        self.init_failed = Signal()

    def elaborate(self, platform: object) -> Module:
        m = Module()
        pins = platform.request("camera", 0)
        m.domains.pclk = ClockDomain("pclk")
        m.d.comb += ClockSignal("pclk").eq(pins.pclk.i)
        platform.add_clock_constraint(pins.pclk.i, self.pclk_hz)
        m.submodules.pclk_rst = ResetSynchronizer(ResetSignal("sync"), domain="pclk")

        m.submodules.chain = chain = self.chain
        m.d.comb += [
            chain.pads.vsync.eq(pins.vsync.i), chain.pads.href.eq(pins.href.i), chain.pads.data.eq(pins.data.i),
            chain.config.eq(chain.config.shape().const(self.config)),
            chain.camera.enable.eq(self.init_done), chain.camera.format.eq(self.mode.fmt),
            chain.camera.swap.eq(self.mode.swap),
        ]

        m.submodules.init = init = SCCBInitPlayer(self.sensor, self.mode.table, self.clk_hz)
        m.d.comb += [
            pins.sioc.o.eq(0), pins.sioc.oe.eq(init.sccb.pads.scl_oe),
            pins.siod.o.eq(0), pins.siod.oe.eq(init.sccb.pads.sda_oe), init.sccb.pads.sda_i.eq(pins.siod.i),
            pins.xclk.o.eq(self.xclk), pins.reset.o.eq(0), pins.pwdn.o.eq(0),
            self.init_done.eq(init.done), self.init_failed.eq(init.failed),
        ]

        m.d.comb += [chain.camera.laser.eq(LaserMode.ON), pins.laser.o.eq(chain.laser)]
        return m

