"""The compiled camera SoC (what ``plazer live --device verilator`` runs): configured through its registers as
a board is, the sensor's PCLK slower and faster than the pipeline clock, every frame bit-exact with the model
in the packets and in the windows, and a link that takes nothing losing whole packets, never frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from plazer.sim import verilator_soc
from plazer.sim.sccb import SCCBSlave
from plazer.sim.verilator_camera import VerilatorCamera

from plazer import model, sensors, spec
from plazer import packets as K
from plazer.pixelformat import PixelFormat, dvp_pixels, sensor_bytes
from plazer.sensors import SensorTiming

pytestmark = pytest.mark.skipif(not verilator_soc.available(), reason="needs the verilator wheel, g++ and make")

W, H = 32, 24
# a small OV7670 mode: the real sensor's address, ID and the first registers of its table
MODE = dataclasses.replace(sensors.OV7670.default_mode, name=f"{W}x{H}@test",
                           timing=SensorTiming(W, H, h_blank=10, vsync_lines=1, back_lines=2, front_lines=2),
                           table=sensors.OV7670.default_mode.table[:6])
CONFIG = model.Config.from_sigma(1.0, taps=spec.MAX_TAPS, threshold=40, min_weight=1)
CLOCK_NS = 1e9 / verilator_soc.CLOCK_HZ


def lined(k: int) -> np.ndarray:
    rng = np.random.default_rng(k)
    f = rng.integers(0, 60, (H, W, 3), dtype=np.uint8)
    f[5 + k % 11, :, 0] = 250
    f[:, 3 + k % 17, 0] = 250
    return f


def camera(pclk_ns: float, **slave: object) -> VerilatorCamera:
    return VerilatorCamera(sensors.OV7670, max_width=W, max_height=H, pclk_ns=pclk_ns,
                           slave=SCCBSlave(sensors.OV7670, **slave))


def play(cam: VerilatorCamera, frames: list[np.ndarray]) -> list[K.ResultsPacket]:
    for f in frames:
        cam.play(MODE.timing, f)
    cam.play(MODE.timing, np.zeros((0, 0), np.uint8))  # a VSYNC and blanking after the last frame
    cam.idle(2000)
    reader = K.PacketReader()
    got = reader.feed(cam.read()) + reader.flush()
    assert reader.corrupt == 0
    return got


@pytest.mark.parametrize("pclk_ns", [41.67, 4.0], ids=["pclk-24MHz", "pclk-250MHz"])
def test_configured_as_a_board_then_every_frame_bit_exact_at_any_pclk(pclk_ns: float) -> None:
    """24 MHz is the OV7670's VGA PCLK, 6.25 pipeline clocks each; at 250 MHz a PCLK is shorter than the
    pipeline clock (pixels still arrive slower than the pipeline takes them: two PCLKs each)."""
    cam = camera(pclk_ns)
    try:
        cfg, writes = cam.start(MODE, CONFIG, (spec.Window.full(W, H),), spec.LaserMode.ON)
        table = [(reg, value) for reg, value in MODE.table if reg >= 0]  # without the reset's delay
        assert writes == len(table) > 3 and cam.slave.writes == table  # through SCCB_CMD, bit by bit
        data = [sensor_bytes(lined(k), PixelFormat.RGB565, False) for k in range(3)]
        got = play(cam, data)
        assert [p.frame for p in got] == [0, 1, 2]
        for p, d in zip(got, data, strict=True):
            exp = model.process(dvp_pixels(d, PixelFormat.RGB565, False), cfg)
            assert np.array_equal(p.windows[0].columns, exp.columns)
            assert np.array_equal(p.windows[0].rows, exp.rows)
            assert p.flags == K.FLAG_LASER_LIT and p.errors == 0
        last = cam.device.results()[0]  # the windows hold the last camera frame, as the IRQ reader sees them
        assert np.array_equal(last.columns, got[-1].windows[0].columns)
        st = cam.status()
        assert (st["width"], st["height"], st["frames"], st["dropped"], st["errors"]) == (W, H, 3, 0, set())
        period_pclks = MODE.timing.frame_pclks
        assert abs(st["period_clocks"] - period_pclks * pclk_ns / CLOCK_NS) <= 2  # VSYNC to VSYNC, measured
        assert cam.laser_lit() == [True, True, True]
    finally:
        cam.close()


def test_a_wrong_sensor_stops_the_start_with_a_clear_error() -> None:
    cam = camera(41.67, ids={0x0A: 0x77})
    try:
        with pytest.raises(sensors.SensorError, match="not an OV7670"):
            cam.start(MODE, CONFIG, (spec.Window.full(W, H),), spec.LaserMode.ON)
        assert cam.slave.writes == []
    finally:
        cam.close()


def test_a_link_that_takes_nothing_loses_whole_packets_never_frames() -> None:
    cam = camera(41.67)
    try:
        cfg, _ = cam.start(MODE, CONFIG, (spec.Window.full(W, H),), spec.LaserMode.ON)
        data = [sensor_bytes(lined(k), PixelFormat.RGB565, False) for k in range(4)]
        cam.play(MODE.timing, data[0])  # its packet is out within the frame's blanking
        cam.link_ready = False  # frame 1's packet waits in the queue; frame 2 finds it busy and is not streamed
        cam.play(MODE.timing, data[1])
        cam.play(MODE.timing, data[2])
        cam.link_ready = True
        got = play(cam, data[3:])
        assert [p.frame for p in got] == [0, 1, 3]
        for p in got:
            exp = model.process(dvp_pixels(data[p.frame], PixelFormat.RGB565, False), cfg)
            assert np.array_equal(p.windows[0].rows, exp.rows)
        st = cam.status()
        assert (st["frames"], st["dropped"]) == (4, 0)  # every frame measured; only its packet was skipped
    finally:
        cam.close()
