"""The camera side of a board top: a DVP sensor on header pins, wired to the SoC's camera input.

:class:`CameraPins` holds what every board with a camera needs, so the ULX3S and DE1-SoC tops differ only in
their pins and clocks:

- the ``pclk`` clock domain, clocked by the sensor's PCLK pin and constrained at the fastest PCLK of any of
  the sensor's modes (:mod:`plazer.sensors`), so every mode the host may pick later is inside the timing
  the build was checked for;
- the pins onto a camera build of :class:`~plazer.gateware.soc.PlazerSoC` (``camera=True``): DVP in, SCCB
  (open drain) out, the laser's MOSFET gate, XCLK from the board's PLL output or divider; the sensor's
  RESET and PWDN held inactive.

Everything else is the SoC's and reached through its registers: the host checks the sensor's ID and runs
its register table over SCCB_CMD (:meth:`plazer.device.Device.sccb`), sets the frame size and the pipeline
configuration, and switches CAMERA_CTRL.SOURCE to the camera (``plazer live --device serial:PORT``).  The
SoC is built for the sensor's largest frame (:func:`largest_frame`), so every mode fits.
"""

from __future__ import annotations

from amaranth import ClockDomain, ClockSignal, Elaboratable, Module, ResetSignal, Signal
from amaranth.build import Attrs, Pins, PinsN, Resource, Subsignal
from amaranth.lib.cdc import ResetSynchronizer

from plazer import sensors, spec

__all__ = ["CAMERAS", "camera_resource", "largest_frame", "fastest_pclk_hz", "camera_soc_options", "add_pclk_domain",
           "CameraPins"]

CAMERAS = tuple(sensors.SENSORS)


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


def camera_soc_options(camera: str) -> dict:
    """The :class:`~plazer.gateware.soc.PlazerSoC` options of a board build for ``camera``: its largest frame,
    a camera input, a packet output, and a background store for alternate laser frames when the sensor's
    frames fit one (the OV7670's VGA does; the OV5640's would need the board's SDRAM)."""
    width, height = largest_frame(sensors.sensor(camera))
    return {"max_width": width, "max_height": height, "camera": True, "packets": True,
            "background": width * height <= spec.BACKGROUND_MAX_PIXELS}


def add_pclk_domain(m: Module) -> None:
    """Define the sensor's ``pclk`` domain in a board top (:class:`CameraPins` clocks it)."""
    m.domains.pclk = ClockDomain("pclk")


class CameraPins(Elaboratable):
    """The ``camera`` resource onto ``soc`` (a camera build); ``xclk`` is the sensor clock the board made (a
    PLL output or a divider) at ``xclk_hz``.  ``domain`` is the SoC's clock domain (the board's renamed one).

    The board top defines the ``pclk`` domain (:func:`add_pclk_domain`): a domain must be defined in a
    module above every one that uses it, and the SoC is beside this one, not below it."""

    def __init__(self, camera: str, soc: object, *, xclk_hz: float = sensors.XCLK_HZ, domain: str = "sync") -> None:
        self.sensor = sensors.sensor(camera)
        self.soc = soc
        self.domain = domain
        self.pclk_hz = fastest_pclk_hz(self.sensor) * xclk_hz / sensors.XCLK_HZ  # PCLK scales with XCLK
        self.xclk = Signal()

    def elaborate(self, platform: object) -> Module:
        m = Module()
        pins = platform.request("camera", 0)
        m.d.comb += ClockSignal("pclk").eq(pins.pclk.i)
        platform.add_clock_constraint(pins.pclk.i, self.pclk_hz)
        m.submodules.pclk_rst = ResetSynchronizer(ResetSignal(self.domain), domain="pclk")
        soc = self.soc
        m.d.comb += [
            soc.dvp.vsync.eq(pins.vsync.i), soc.dvp.href.eq(pins.href.i), soc.dvp.data.eq(pins.data.i),
            pins.sioc.o.eq(0), pins.sioc.oe.eq(soc.sccb.scl_oe),
            pins.siod.o.eq(0), pins.siod.oe.eq(soc.sccb.sda_oe), soc.sccb.sda_i.eq(pins.siod.i),
            pins.xclk.o.eq(self.xclk), pins.reset.o.eq(0), pins.pwdn.o.eq(0),
            pins.laser.o.eq(soc.laser),
        ]
        return m
