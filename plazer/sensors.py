"""The camera sensors PLazeR configures over SCCB: addresses, product IDs, modes, timing and init tables.

The tables are written from the sensors' documents (named per sensor below and in ``docs/camera.md``) and
set only what the live rangefinder depends on: the clock (hence PCLK and the frame rate), the output
window and size, the line and frame totals, the pixel format and byte order, and the sync polarities the
DVP input expects (VSYNC high during vertical sync, HREF high while a line's pixels flow, data sampled on
PCLK's rising edge).  Image-quality settings (exposure, gain, white balance, gamma, colour matrix) stay at
the sensor's reset values.  Each mode's PCLK follows from its registers by the sensor's clock tree
(:func:`ov7670_pclk_hz`, :func:`ov5640_pclk_hz`) and is checked against what the mode's timing needs and
against the DVP port's maximum.

A host or firmware runs a table through any :class:`SCCBBus` (the SoC's SCCB master, or a model):
:func:`check_id` reads the product ID first, so a wrong or silent sensor is a one-line error before
anything is written.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from .errors import PlazerError
from .pixelformat import BYTES_PER_PIXEL, PixelFormat, frame_size

DVP_MAX_PCLK_HZ = 96e6  # the OV5640 datasheet's DVP output limit; the OV7670 runs far below it
XCLK_HZ = 24e6  # the sensor clock the boards supply (a PLL output of the FPGA)


class SensorError(PlazerError):
    """The sensor did not answer on SCCB, or answered with another product's ID."""


class SCCBNoAnswer(SensorError):
    """Nobody drove the ninth bit low: wrong address, no power, no XCLK, or SIO_C/SIO_D not connected."""


class SCCBBus(Protocol):
    """One register access at a time on a sensor's SCCB; raises :class:`SCCBNoAnswer` when unanswered."""

    def write(self, device: int, reg: int, value: int, *, wide: bool) -> None: ...

    def read(self, device: int, reg: int, *, wide: bool) -> int: ...


@dataclass(frozen=True)
class SensorTiming:
    """Line and frame timing of one sensor mode, in pixel times and lines (``bytes_per_pixel`` PCLKs per
    pixel: two, or one for a Bayer mosaic)."""

    width: int
    height: int
    h_blank: int  # pixel times with HREF low per line
    vsync_lines: int
    back_lines: int  # from VSYNC falling to the first HREF
    front_lines: int  # from the last HREF to VSYNC rising
    bytes_per_pixel: int = BYTES_PER_PIXEL

    @property
    def line_pclks(self) -> int:
        return (self.width + self.h_blank) * self.bytes_per_pixel

    @property
    def frame_lines(self) -> int:
        return self.vsync_lines + self.back_lines + self.height + self.front_lines

    @property
    def frame_pclks(self) -> int:
        return self.line_pclks * self.frame_lines

    def pclk_hz(self, fps: float) -> float:
        """The PCLK this mode needs for ``fps`` frames per second."""
        return self.frame_pclks * fps


def from_totals(width: int, height: int, hts: int, vts: int, vsync_lines: int = 4,
                bytes_per_pixel: int = BYTES_PER_PIXEL) -> SensorTiming:
    """A timing from the sensor's total line length and frame height registers (HTS, VTS).

    The split of the vertical blanking into VSYNC width and porches is this model's choice: the sensor
    sets it by registers, and the DVP input depends only on the edges.
    """
    blank = vts - height - vsync_lines
    return SensorTiming(width, height, hts - width, vsync_lines, blank - blank // 2, blank // 2, bytes_per_pixel)


Write = tuple[int, int]  # (register, value)
DELAY = (-1, 10)  # in a table: wait 10 ms (after a software reset)


@dataclass(frozen=True)
class SensorMode:
    name: str  # as the CLI's --mode names it: WIDTHxHEIGHT@FPS
    timing: SensorTiming
    fps: int
    fmt: PixelFormat
    swap: bool
    table: tuple[Write, ...]
    pclk_hz: float  # from the table's clock registers and XCLK_HZ

    @property
    def frame(self) -> tuple[int, int]:
        """The pipeline's frame (width, height): the sensor's, or its red sites' grid in RAW8."""
        return frame_size(self.fmt, self.timing.width, self.timing.height)


@dataclass(frozen=True)
class Sensor:
    name: str
    device: int  # 7-bit SCCB address
    wide: bool  # 16-bit register addresses
    ids: tuple[Write, ...]  # (register, expected value) read back before configuring
    modes: dict[str, SensorMode] = field(default_factory=dict)

    @property
    def default_mode(self) -> SensorMode:
        return next(iter(self.modes.values()))

    def mode(self, name: str | None) -> SensorMode:
        if name is None:
            return self.default_mode
        if name not in self.modes:
            raise SensorError(f"the {self.name} has no mode {name!r}; modes: {', '.join(self.modes)}")
        return self.modes[name]


def _registers(table: Sequence[Write]) -> dict[int, int]:
    regs: dict[int, int] = {}
    for reg, value in table:
        if reg >= 0:
            regs[reg] = value
    return regs


# --------------------------------------------------------------------------------------------------------------
# OV7670 (OmniVision OV7670/OV7171 datasheet v1.4 and the OV7670 Implementation Guide v1.0): 8-bit registers,
# SCCB address 0x21 (0x42 write / 0x43 read on the wire); product ID PID 0x0A = 0x76, VER 0x0B = 0x73.


def ov7670_pclk_hz(regs: dict[int, int], xclk: float = XCLK_HZ) -> float:
    """PCLK from CLKRC (0x11) and DBLV (0x6B): XCLK itself when CLKRC[6] is set, else
    XCLK x PLL / (2 x (CLKRC[5:0] + 1)), PLL = 1, 4, 6 or 8 from DBLV[7:6]."""
    clkrc, dblv = regs.get(0x11, 0x80), regs.get(0x6B, 0x0A)
    if clkrc & 0x40:
        return xclk
    return xclk * (1, 4, 6, 8)[dblv >> 6] / (2 * ((clkrc & 0x3F) + 1))


def _ov7670_vga(rgb: bool) -> tuple[Write, ...]:
    return (
        (0x12, 0x80), DELAY,  # COM7: reset every register
        (0x11, 0x40), (0x6B, 0x0A),  # CLKRC: XCLK straight through, DBLV: PLL bypassed -> PCLK = XCLK
        (0x12, 0x04 if rgb else 0x00),  # COM7: VGA, RGB or YUV
        (0x40, 0xD0 if rgb else 0xC0),  # COM15: full output range 00-FF, RGB565 when RGB
        (0x8C, 0x00),  # RGB444 off
        (0x0C, 0x00), (0x3E, 0x00),  # COM3/COM14: no scaling, no downsampling, no PCLK divider
        (0x70, 0x3A), (0x71, 0x35), (0x72, 0x11), (0x73, 0xF0), (0xA2, 0x02),  # scaling regs at VGA: 1:1
        (0x17, 0x13), (0x18, 0x01), (0x32, 0xB6),  # HSTART/HSTOP/HREF: the 640-pixel window
        (0x19, 0x02), (0x1A, 0x7A), (0x03, 0x0A),  # VSTART/VSTOP/VREF: the 480-line window
        (0x15, 0x00),  # COM10: VSYNC high, HREF (not HSYNC), PCLK free running, data on the rising edge
        (0x3A, 0x04), (0x3D, 0x88),  # TSLB/COM13: Y U Y V order (TSLB[3] = COM13[0] = 0)
    )


OV7670_VGA_TIMING = SensorTiming(640, 480, h_blank=144, vsync_lines=3, back_lines=17, front_lines=10)

OV7670 = Sensor("OV7670", device=0x21, wide=False, ids=((0x0A, 0x76), (0x0B, 0x73)))
# RGB565 first (the default): a red line laser stands out in the red channel far more than in Y.
OV7670.modes["640x480@30"] = SensorMode(
    "640x480@30", OV7670_VGA_TIMING, 30, PixelFormat.RGB565, False, _ov7670_vga(True),
    ov7670_pclk_hz(_registers(_ov7670_vga(True))))
OV7670.modes["640x480@30-yuv422"] = SensorMode(
    "640x480@30-yuv422", OV7670_VGA_TIMING, 30, PixelFormat.YUV422, False, _ov7670_vga(False),
    ov7670_pclk_hz(_registers(_ov7670_vga(False))))

# --------------------------------------------------------------------------------------------------------------
# OV5640 (OmniVision OV5640 datasheet v2.03 and the OV5640 Camera Module Software Application Notes): 16-bit
# registers, SCCB address 0x3C (0x78 / 0x79 on the wire); CHIP_ID 0x300A/0x300B = 0x56/0x40.


def ov5640_pclk_hz(regs: dict[int, int], xclk: float = XCLK_HZ) -> float:
    """PCLK in DVP mode from the PLL registers, by the clock tree the Linux driver documents
    (drivers/media/i2c/ov5640.c): XCLK / PREDIV (0x3037[3:0]) x MULT (0x3036) / SYSDIV (0x3035[7:4])
    / ROOTDIV (2 if 0x3037[4]) / BITDIV (2 in 8-bit mode, 0x3034[3:0] = 8) / PCLKDIV (2^0x3108[5:4])
    / 2^0x3035[3:0]."""
    vco = xclk / (regs[0x3037] & 0x0F) * regs[0x3036]
    if not 500e6 <= vco <= 1000e6:
        raise ValueError(f"OV5640 PLL at {vco / 1e6:.0f} MHz is outside 500..1000 MHz")
    root = 2 if regs[0x3037] & 0x10 else 1
    bit = 2 if regs[0x3034] & 0x0F == 0x8 else 2.5
    return vco / (regs[0x3035] >> 4) / root / bit / 2 ** ((regs[0x3108] >> 4) & 3) / 2 ** (regs[0x3035] & 0x0F)


_OV5640_COMMON: tuple[Write, ...] = (
    (0x3103, 0x11), (0x3008, 0x82), DELAY,  # system clock from the pad; software reset
    (0x3008, 0x42),  # software power down while configuring
    (0x3103, 0x03),  # system clock from the PLL
    (0x3017, 0xFF), (0x3018, 0xFF),  # pads: VSYNC, HREF, PCLK and D[9:0] are outputs
    (0x300E, 0x58),  # DVP on, MIPI off
    # PLL: 24 MHz / 6 x 168 = 672 MHz; / 1 / 2 (root) / 2 (8-bit) / 1 / 2 -> PCLK 84 MHz; SCLK / 4
    (0x3034, 0x18), (0x3035, 0x11), (0x3036, 0xA8), (0x3037, 0x16), (0x3108, 0x02),
    (0x4740, 0x22),  # DVP polarity: PCLK rising edge, HREF active high, VSYNC active high
)
# FORMAT CONTROL 00 (0x4300) and the ISP's format mux (0x501F, bits 2:0)
_OV5640_YUV422 = ((0x4300, 0x30), (0x501F, 0x00))  # YUV422, Y U Y V; ISP output YUV
_OV5640_RAW8 = ((0x4300, 0x03), (0x501F, 0x03))  # Bayer RGGB (R G R G / G B G B); ISP RAW after DPC


def _ov5640_window(x0: int, y0: int, x1: int, y1: int, width: int, height: int, hts: int, vts: int,
                   subsample: bool) -> tuple[Write, ...]:
    def pair(reg: int, value: int) -> tuple[Write, Write]:
        return ((reg, value >> 8), (reg + 1, value & 0xFF))

    step = 0x31 if subsample else 0x11
    return (
        (0x3814, step), (0x3815, step),  # horizontal / vertical odd-even increments
        *pair(0x3800, x0), *pair(0x3802, y0), *pair(0x3804, x1), *pair(0x3806, y1),  # array window
        *pair(0x3808, width), *pair(0x380A, height),  # output size
        *pair(0x380C, hts), *pair(0x380E, vts),  # line and frame totals
        *pair(0x3810, 16), *pair(0x3812, 4),  # ISP window offsets
    )


def _ov5640_table(window: tuple[Write, ...], fmt: tuple[Write, ...] = _OV5640_YUV422) -> tuple[Write, ...]:
    return (*_OV5640_COMMON, *fmt, *window, (0x3008, 0x02))  # wake up: streaming starts


OV5640 = Sensor("OV5640", device=0x3C, wide=True, ids=((0x300A, 0x56), (0x300B, 0x40)))
for _name, _timing, _fps, _window in (
    ("1280x720@30", from_totals(1280, 720, 1892, 740), 30,
     _ov5640_window(0, 250, 2623, 1705, 1280, 720, 1892, 740, subsample=True)),
    ("1920x1080@15", from_totals(1920, 1080, 2500, 1120), 15,
     _ov5640_window(336, 434, 2287, 1521, 1920, 1080, 2500, 1120, subsample=False)),
):
    _table = _ov5640_table(_window)
    OV5640.modes[_name] = SensorMode(_name, _timing, _fps, PixelFormat.YUV422, False, _table,
                                     ov5640_pclk_hz(_registers(_table)))
# The same PLL and window in RAW8: one byte a photosite, so the same 84 MHz PCLK carries 60 frames/s (the
# Linux driver's DVP clock model: PCLK = HTS x VTS x fps x bytes per pixel); the pipeline sees the red sites.
_table = _ov5640_table(_ov5640_window(0, 250, 2623, 1705, 1280, 720, 1892, 740, subsample=True), _OV5640_RAW8)
OV5640.modes["1280x720@60-raw8"] = SensorMode(
    "1280x720@60-raw8", from_totals(1280, 720, 1892, 740, bytes_per_pixel=1), 60, PixelFormat.RAW8_RED, False,
    _table, ov5640_pclk_hz(_registers(_table)))

SENSORS = {"ov7670": OV7670, "ov5640": OV5640}


def sensor(name: str) -> Sensor:
    if name not in SENSORS:
        raise SensorError(f"unknown camera {name!r}; cameras: {', '.join(SENSORS)}")
    return SENSORS[name]


def check_id(bus: SCCBBus, sensor: Sensor) -> None:
    """Read the product ID; :class:`SensorError` naming what answered (or that nothing did)."""
    try:
        got = [bus.read(sensor.device, reg, wide=sensor.wide) for reg, _ in sensor.ids]
    except SCCBNoAnswer:
        raise SCCBNoAnswer(
            f"no {sensor.name} answers at SCCB address 0x{sensor.device:02X} (write 0x{sensor.device << 1:02X}): "
            "check power, XCLK, SIO_C/SIO_D and their pull-ups") from None
    want = [v for _, v in sensor.ids]
    if got != want:
        regs = ", ".join(f"0x{r:0{4 if sensor.wide else 2}X}=0x{g:02X}" for (r, _), g in zip(sensor.ids, got))
        raise SensorError(f"the camera at SCCB 0x{sensor.device:02X} is not an {sensor.name}: read {regs}, "
                          f"expected {', '.join(f'0x{v:02X}' for v in want)}")


def configure(bus: SCCBBus, sensor: Sensor, mode: SensorMode, *, sleep: object = None) -> int:
    """Check the ID, then run the mode's table; returns the number of register writes.

    ``sleep(seconds)`` is called for the table's delays (``time.sleep`` on hardware; a simulation passes
    its own or nothing, since its register file needs no settling).
    """
    check_id(bus, sensor)
    writes = 0
    for reg, value in mode.table:
        if reg < 0:
            if callable(sleep):
                sleep(value / 1000)
            continue
        bus.write(sensor.device, reg, value, wide=sensor.wide)
        writes += 1
    return writes
