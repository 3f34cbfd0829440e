"""The SoC with a camera input: the host reaches the sensor over SCCB through the registers, switches the
pipeline to the camera, and every camera frame's results come out bit-exact with the model, in the windows
(STATUS.DONE per frame) and as packets; host-fed frames keep working beside it."""

from __future__ import annotations

import numpy as np
import pytest
from plazer.sim.amaranth_soc import AmaranthTransport
from plazer.sim.camera import SimulatedCamera
from plazer.sim.frames import moving_lines
from plazer.sim.sccb import SCCBSlave

from plazer import model, sensors, spec
from plazer import packets as K
from plazer.device import Device, DeviceError
from plazer.errors import ConfigError
from plazer.pixelformat import PixelFormat, dvp_pixels, sensor_bytes
from plazer.sensors import SensorTiming

TIMING = SensorTiming(20, 12, h_blank=6, vsync_lines=1, back_lines=1, front_lines=1)
CONFIG = model.Config.from_sigma(0.8, taps=3, threshold=40, min_weight=1)


def camera_device(sensor: sensors.Sensor = sensors.OV7670, **slave: object) -> tuple[Device, SimulatedCamera]:
    cam = SimulatedCamera(SCCBSlave(sensor, **slave), TIMING, pclk_ns=10)
    # a 0.8 MHz "clock" for the SCCB divider: 2 clocks a quarter bit, so an access is a few hundred clocks
    t = AmaranthTransport(taps=3, max_width=24, max_height=16, camera=cam, clk_hz=0.8e6)
    dev = Device(t)
    dev.probe()
    return dev, cam


def test_the_host_checks_the_sensor_and_runs_its_table_through_the_soc_registers() -> None:
    dev, cam = camera_device()
    assert dev.info.camera and dev.info.packets and not dev.info.background
    mode = sensors.OV7670.default_mode
    writes = sensors.configure(dev.sccb(), sensors.OV7670, mode[:3] if isinstance(mode, list) else mode)
    assert cam.slave.writes == [(r, v) for r, v in mode.table if r >= 0][:writes]
    assert writes == len(cam.slave.writes) > 10


def test_a_silent_or_wrong_sensor_is_a_clear_error() -> None:
    dev, _ = camera_device(silent=True)
    with pytest.raises(sensors.SCCBNoAnswer, match="no OV7670 answers"):
        sensors.check_id(dev.sccb(), sensors.OV7670)
    dev, _ = camera_device(ids={0x0A: 0x77})
    with pytest.raises(sensors.SensorError, match="not an OV7670"):
        sensors.check_id(dev.sccb(), sensors.OV7670)


def test_camera_frames_come_out_bit_exact_in_the_windows_and_as_packets() -> None:
    dev, cam = camera_device()
    cfg = dev.configure(CONFIG)
    frames = [moving_lines(k) for k in range(3)]
    fmt = PixelFormat.RGB565
    data = [sensor_bytes(f, fmt, False) for f in frames]
    dev.start_camera(20, 12, fmt)
    assert dev.regs.camera_ctrl.read().source == spec.FrameSource.CAMERA
    for d in data:
        cam.show(d)
    done = []
    t = dev.t
    for _ in range(3):
        while not dev.regs.status.done.read():
            t.tick(200)
        dev.regs.status.done.clear()
        done.append(dev.results()[0])
    t.tick(2000)
    reader = K.PacketReader()
    got = reader.feed(bytes(cam.packets))
    assert [p.frame for p in got] == [0, 1, 2] and reader.corrupt == 0
    for pos, p, d in zip(done, got, data):
        exp = model.process(dvp_pixels(d, fmt, False), cfg)
        assert np.array_equal(pos.columns, exp.columns) and np.array_equal(pos.rows, exp.rows)
        w = p.windows[0]
        assert np.array_equal(w.columns, exp.columns) and np.array_equal(w.rows, exp.rows)
        assert p.flags == K.FLAG_LASER_LIT and p.errors == 0
    st = dev.camera_status()
    assert (st["width"], st["height"], st["frames"], st["dropped"], st["errors"]) == (20, 12, 3, 0, set())
    assert st["period_clocks"] > 0
    assert cam.laser_lit == [True, True, True]

    # START is refused while the camera is the source; back on the host, frames are pushed as before
    dev.regs.ctrl.write(start=1)
    assert "START_BUSY" in dev.errors()
    dev.clear_errors()
    dev.stop_camera()
    host = moving_lines(7)
    pos = dev.process(host)
    exp = model.process(host, cfg)
    assert np.array_equal(pos.columns, exp.columns) and np.array_equal(pos.rows, exp.rows)
    assert len(K.PacketReader().feed(bytes(cam.packets))) == 3  # host frames send no packet


def test_a_camera_frame_of_the_wrong_size_sets_errors_camera_and_the_next_frame_is_measured() -> None:
    dev, cam = camera_device()
    cfg = dev.configure(CONFIG)
    fmt = PixelFormat.RGB565
    dev.start_camera(20, 12, fmt)
    short = sensor_bytes(moving_lines(1)[:9], fmt, False)
    good = sensor_bytes(moving_lines(2), fmt, False)
    cam.show(short)
    cam.show(good)
    while cam.played < 2:
        dev.t.tick(500)
    dev.t.tick(2000)
    assert "CAMERA" in dev.errors() and "SIZE_MISMATCH" in dev.camera_status()["errors"]
    got = K.PacketReader().feed(bytes(cam.packets))
    assert [p.frame for p in got] == [1]
    exp = model.process(dvp_pixels(good, fmt, False), cfg)
    assert np.array_equal(got[0].windows[0].rows, exp.rows)
    dev.clear_errors()
    assert dev.camera_status()["errors"] == set() and not dev.errors()


def test_a_link_that_stalls_loses_packets_whole_but_no_frame() -> None:
    dev, cam = camera_device()
    cfg = dev.configure(CONFIG)
    fmt = PixelFormat.RGB565
    data = [sensor_bytes(moving_lines(k), fmt, False) for k in range(4)]
    dev.start_camera(20, 12, fmt)
    cam.link_ready = False  # frame 0's packet waits in the queue; frames 1 and 2 find it not empty
    for d in data[:3]:
        cam.show(d)
    done = []
    for k in range(4):
        while not dev.regs.status.done.read():
            dev.t.tick(200)
        dev.regs.status.done.clear()
        done.append(dev.results()[0])
        if k == 2:
            cam.link_ready = True
            dev.t.tick(3000)  # frame 0's packet drains
            cam.show(data[3])
    dev.t.tick(3000)
    reader = K.PacketReader()
    got = reader.feed(bytes(cam.packets))
    assert [p.frame for p in got] == [0, 3] and reader.corrupt == 0
    for pos, d in zip(done, data):  # every frame measured whole, none cut by the stalled link
        exp = model.process(dvp_pixels(d, fmt, False), cfg)
        assert np.array_equal(pos.columns, exp.columns) and np.array_equal(pos.rows, exp.rows)
    for p in got:
        exp = model.process(dvp_pixels(data[p.frame], fmt, False), cfg)
        assert np.array_equal(p.windows[0].columns, exp.columns) and p.errors == 0
    st = dev.camera_status()
    assert (st["frames"], st["dropped"], st["errors"]) == (4, 0, set())


def test_a_build_without_a_camera_says_so() -> None:
    dev = Device(AmaranthTransport(taps=3, max_width=24, max_height=16))
    dev.probe()
    assert not dev.info.camera
    with pytest.raises(DeviceError, match="no camera input"):
        dev.sccb()
    dev.regs.camera_ctrl.write_raw(1)
    assert "BAD_VALUE" in dev.errors()


def test_streaming_is_refused_on_a_build_without_a_packet_output() -> None:
    dev, _ = camera_device()
    dev.configure(CONFIG)
    object.__setattr__(dev.info, "packets", False)
    with pytest.raises(ConfigError, match="no packet output"):
        dev.start_camera(20, 12, PixelFormat.RGB565)
