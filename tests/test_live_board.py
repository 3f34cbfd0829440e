"""``plazer live`` on a camera board, end to end in simulation: the CLI's board path talks to a camera build
of the SoC behind the UART bridge (as on the ULX3S) through a simulated serial port, with a sensor model on
the camera pins.  It checks the sensor's ID and runs its table over SCCB through the SoC's registers,
configures the pipeline, switches the camera on with streaming, ranges the packets that share the line with
the bridge's replies, and leaves the board on host frames."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest
from plazer.sim.camera import SimulatedCamera
from plazer.sim.sccb import SCCBSlave
from plazer.sim.serial import SimulatedSerialPort, SoCTarget

from plazer import cli, imageio, model, sensors, spec
from plazer.commands import live
from plazer.commands.demo import RigPlan
from plazer.device import Device
from plazer.pixelformat import dvp_pixels, sensor_bytes
from plazer.sensors import SensorTiming
from plazer.transports.serial import SerialTransport

W, H = 32, 24
TIMING = SensorTiming(W, H, h_blank=6, vsync_lines=1, back_lines=1, front_lines=1)
PIPELINE = ["--taps", "3", "--sigma", "0.8", "--threshold", "40", "--min-weight", "4"]


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, np.ndarray]:
    out = tmp_path_factory.mktemp("rig") / "demo"
    assert cli.main(["demo", "--device", "model", "--size", f"{W}x{H}", "--no-compare", *PIPELINE,
                     "--out", str(out)]) == 0
    return out / "calibration.yml", imageio.load_image(out / "frame.png")


@pytest.mark.slow  # the whole SoC and the UART in Amaranth's simulator: a few minutes
def test_live_configures_a_camera_board_over_its_link_and_ranges_its_packets(
        rig: tuple[object, np.ndarray], capsys: pytest.CaptureFixture) -> None:
    calibration, frame = rig
    capsys.readouterr()
    base = sensors.OV7670.default_mode
    mode = dataclasses.replace(base, name=f"{W}x{H}@30", timing=TIMING, table=base.table[:6])
    data = sensor_bytes(frame, mode.fmt, mode.swap)
    camera = SimulatedCamera(SCCBSlave(sensors.OV7670), TIMING, pclk_ns=1500, stream=itertools.repeat(data))
    # 4 clocks a bit at 1 Mbaud; the SoC's SCCB divider from a 0.8 MHz "clock" (2 clocks a quarter bit)
    target = SoCTarget(taps=3, max_width=W, max_height=H, camera=True, packets=True, clk_hz=0.8e6)
    port = SimulatedSerialPort(target, divisor=4, timeout=0.002, camera=camera)
    args = cli.build_parser().parse_args(["live", "--device", "serial:sim", "--camera", "ov7670", "--frames", "3",
                                          "--json-lines", "--calibration", str(calibration), *PIPELINE])
    assert live.stream_board(port, args, sensors.OV7670, mode, name="sim", sleep=lambda s: None,
                             silence_s=120) == 0
    out, err = capsys.readouterr()
    lines = [json.loads(x) for x in out.splitlines()]
    assert len(lines) == 3 and [x["dropped"] for x in lines] == [0, 0, 0], err
    assert np.diff([x["frame"] for x in lines]).tolist() == [1, 1]
    assert camera.slave.writes == [w for w in mode.table if w[0] >= 0]  # the table, in order, over SCCB

    cfg = model.Config.from_sigma(0.8, taps=3, threshold=40, min_weight=4)
    exp = model.process(dvp_pixels(data, mode.fmt, mode.swap), cfg)
    assert np.count_nonzero(exp.columns != spec.POS_NO_RETURN) > 8
    scan = RigPlan(args, "horizontal", (W, H), None).range((exp,))  # the model's positions, ranged the same way
    want = [None if not math.isfinite(r) else round(float(r), 6) for r in scan.range_camera]
    assert all(x["ranges_m"] == want for x in lines)  # every frame the board measured is the model's

    dev = Device(SerialTransport(port))
    dev.probe()
    assert dev.regs.camera_ctrl.read().source == spec.FrameSource.HOST  # left quiet on host frames
    assert "3 frames, 0 dropped, 0 corrupt" in err
