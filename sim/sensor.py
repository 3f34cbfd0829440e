"""Camera sensor models for the simulator: the DVP waveform a real OV7670 or OV5640 puts on its pins.

A sensor sends a frame as VSYNC (a pulse some lines long), blank lines, then per line HREF high for the
line's bytes (two per pixel in RGB565 and YUV422, one per PCLK) and HREF low for the horizontal blanking,
then blank lines until the next VSYNC.  :class:`SensorTiming` holds those counts; the presets follow the
datasheets' frame-timing diagrams (:mod:`plazer.sensors` holds them; ``docs/camera.md`` names the
documents and the figures):

- OV7670 VGA: a line is 784 pixel times (640 with HREF high, 144 low), a frame 510 lines: VSYNC 3 lines,
  17 lines to the first HREF, 480 lines of pixels, 10 lines to the next VSYNC.  Two PCLKs per pixel, so
  30 frames/s needs ``784 * 2 * 510 * 30`` = 23.99 MHz PCLK.
- OV5640 DVP: the line and frame totals are the sensor's HTS and VTS registers (0x380C/0x380D,
  0x380E/0x380F) as the init table sets them; the split of the vertical blanking into VSYNC width and
  porches is this model's choice (VSYNC 4 lines, the rest before and after the picture), which the DVP
  input does not depend on.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
from amaranth.hdl import ClockDomain, Elaboratable, Module
from amaranth.sim import Simulator

from plazer.sensors import OV5640, OV7670, SensorTiming, from_totals

__all__ = ["SensorTiming", "from_totals", "OV7670_VGA", "OV5640_720P", "OV5640_1080P", "waveform", "play",
           "camera_simulator", "PclkTop", "waveform_arrays"]


OV7670_VGA = OV7670.modes["640x480@30"].timing
OV5640_720P = OV5640.modes["1280x720@30"].timing
OV5640_1080P = OV5640.modes["1920x1080@15"].timing


class PclkTop(Elaboratable):
    """``design`` as submodule ``name`` of a top that defines the ``pclk`` domain for the camera pins (a
    domain must be defined above every module that uses it; the simulator adds its clock)."""

    def __init__(self, design: Elaboratable, name: str = "design") -> None:
        self.design, self.name = design, name

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.domains.pclk = ClockDomain("pclk")
        m.submodules[self.name] = self.design
        return m


def camera_simulator(name: str, dut: Elaboratable, *, pclk_ns: float, sync_ns: float) -> Simulator:
    """Amaranth's simulator for a design with a camera side: ``dut`` as submodule ``name`` of a top that
    adds the ``pclk`` domain, with the sensor's PCLK and the pipeline clock as two unrelated clocks."""
    sim = Simulator(PclkTop(dut, name))
    sim.add_clock(pclk_ns * 1e-9, domain="pclk")
    sim.add_clock(sync_ns * 1e-9, domain="sync")
    return sim


def waveform(timing: SensorTiming, frame_bytes: np.ndarray) -> Iterator[tuple[int, int, int]]:
    """``(vsync, href, data)`` for every PCLK of one frame (``frame_bytes``: one row of bytes per line).

    Rows may be longer or shorter than the timing's width and there may be more or fewer of them than its
    height: that is how a test plays a sensor whose frame does not match the configuration.
    """
    line = timing.line_pclks
    for _ in range(timing.vsync_lines * line):
        yield 1, 0, 0
    for _ in range(timing.back_lines * line):
        yield 0, 0, 0
    for row in np.asarray(frame_bytes, dtype=np.uint8):
        for b in row.tolist():
            yield 0, 1, b
        for _ in range(max(timing.bytes_per_pixel, line - len(row))):
            yield 0, 0, 0
    for _ in range(timing.front_lines * line):
        yield 0, 0, 0


def waveform_arrays(timing: SensorTiming, frame_bytes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`plazer.sim.sensor.waveform` as three arrays (vsync, href, data), one entry per PCLK."""
    rows = np.asarray(frame_bytes, dtype=np.uint8)
    line = timing.line_pclks
    n_lines = rows.shape[0]
    row_len = rows.shape[1] if rows.ndim == 2 else 0
    body = max(line, row_len + timing.bytes_per_pixel)
    head = (timing.vsync_lines + timing.back_lines) * line
    total = head + n_lines * body + timing.front_lines * line
    vsync = np.zeros(total, np.uint8)
    href = np.zeros(total, np.uint8)
    dat = np.zeros(total, np.uint8)
    vsync[:timing.vsync_lines * line] = 1
    if n_lines:
        at = head + np.arange(n_lines)[:, None] * body + np.arange(row_len)[None, :]
        href[at.ravel()] = 1
        dat[at.ravel()] = rows.ravel()
    return vsync, href, dat


async def play(ctx: object, pads: object, timing: SensorTiming, frames: Sequence[np.ndarray],
               domain: str = "pclk") -> None:
    """Drive ``pads`` (vsync, href, data) with ``frames`` back to back, one value per PCLK of ``domain``."""
    for frame in frames:
        for vsync, href, byte in waveform(timing, frame):
            ctx.set(pads.vsync, vsync)
            ctx.set(pads.href, href)
            ctx.set(pads.data, byte)
            await ctx.tick(domain)
