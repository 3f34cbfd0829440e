"""The live chain (camera pins -> pipeline -> packets) bit-exact with the model, numbered by sensor frame."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from plazer.sim.live import run_amaranth
from plazer.sim.sensor import waveform, waveform_arrays

from plazer import model, spec
from plazer import packets as K
from plazer.pixelformat import PixelFormat, dvp_pixels, sensor_bytes
from plazer.sensors import SensorTiming

TIMING = SensorTiming(20, 12, h_blank=6, vsync_lines=1, back_lines=1, front_lines=1)
CONFIG = model.Config.from_sigma(0.8, taps=3, threshold=40, min_weight=1)


def lined(k: int, shape: tuple[int, int] = (12, 20)) -> np.ndarray:
    rng = np.random.default_rng(k)
    f = rng.integers(0, 60, (*shape, 3), dtype=np.uint8)
    f[3 + k % 6, :, 0] = 250
    f[:, 2 + k % 9, 0] = 250
    return f


@pytest.mark.parametrize("fmt,swap", [(PixelFormat.RGB565, False), (PixelFormat.YUV422, True)])
def test_every_frame_comes_out_as_a_packet_bit_exact_with_the_model(fmt: PixelFormat, swap: bool) -> None:
    data = [sensor_bytes(lined(k), fmt, swap) for k in range(2)]
    reader = K.PacketReader()
    got = reader.feed(run_amaranth(TIMING, data, CONFIG, fmt=fmt, swap=swap))
    assert [p.frame for p in got] == [0, 1] and reader.corrupt == 0
    for p, d in zip(got, data):
        exp = model.process(dvp_pixels(d, fmt, swap), CONFIG)
        w = p.windows[0]
        assert (w.index, w.axis, w.rect, p.errors, p.frac_bits) == (0, 3, (0, 0, 20, 12), 0, 6)
        assert np.array_equal(w.columns, exp.columns) and np.array_equal(w.rows, exp.rows)
    assert got[1].timestamp - got[0].timestamp == pytest.approx(TIMING.frame_pclks * 10 / 7, abs=3)


def test_a_frame_of_the_wrong_size_gives_no_packet_and_the_next_keeps_its_number() -> None:
    fmt = PixelFormat.RGB565
    wrong = sensor_bytes(lined(1, (11, 20)), fmt)  # one line short: the next start-of-frame comes early
    data = [sensor_bytes(lined(0), fmt), wrong, sensor_bytes(lined(2), fmt)]
    got = K.PacketReader().feed(run_amaranth(TIMING, data, CONFIG, fmt=fmt))
    assert [p.frame for p in got] == [0, 2]
    names = [n for b, n in enumerate(K.ERROR_BITS) if got[1].errors >> b & 1]
    assert "camera_size_mismatch" in names and "sof_mid_frame" in names  # sticky, reported from then on
    exp = model.process(dvp_pixels(data[2], fmt), CONFIG)
    assert np.array_equal(got[1].windows[0].columns, exp.columns)


def test_every_configured_window_comes_out_in_the_packet_bit_exact_with_the_model() -> None:
    fmt = PixelFormat.RGB565
    windows = [spec.Window(2, 1, 15, 9, spec.WindowAxis.COLS), spec.Window(4, 0, 20, 12, spec.WindowAxis.ROWS)]
    data = [sensor_bytes(lined(k), fmt) for k in range(2)]
    got = K.PacketReader().feed(run_amaranth(TIMING, data, CONFIG, fmt=fmt, windows=windows))
    assert [p.frame for p in got] == [0, 1]
    for p, d in zip(got, data):
        exp = model.process_windows(dvp_pixels(d, fmt), CONFIG, windows, geometry=spec.Geometry(20, 16))
        assert [(w.index, w.axis, w.rect) for w in p.windows] == [(0, 1, (2, 1, 15, 9)), (1, 2, (4, 0, 20, 12))]
        for w, e in zip(p.windows, exp, strict=True):
            assert np.array_equal(w.columns, e.columns) and np.array_equal(w.rows, e.rows)


def test_the_array_waveform_is_the_sensor_model_waveform() -> None:
    data = sensor_bytes(lined(0), PixelFormat.RGB565)
    arrays = np.stack(waveform_arrays(TIMING, data), axis=1)
    assert arrays.tolist() == [list(x) for x in waveform(TIMING, data)]


def run_live(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "plazer", "live", *argv], capture_output=True, text=True,
                          timeout=900)


@pytest.mark.parametrize("argv,message", [
    (["--camera", "ov7670", "--device", "uio:0"], "plazer live runs on --device verilator"),
    (["--camera", "ov7670", "--device", "serial:/dev/ttyUSB0"], "a board's ranges need its rig's --calibration"),
    (["--camera", "ov7670", "--scene", "clip.mp4"], "clip.mp4"),
    (["--camera", "ov7670", "--window", "0,0,700,100:cols"], "--window 0"),
    (["--camera", "ov7670", "--window", "0,0,64,64:cols", "--window", "0,0,64,64:rows",
      "--window", "0,0,64,64:both"], "the device has 2 windows"),
    (["--camera", "ov7670", "--mode", "800x600@30"], "has no mode '800x600@30'"),
])
def test_live_refuses_what_it_cannot_do_in_one_line(argv: list[str], message: str) -> None:
    r = run_live(*argv)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == ""


@pytest.mark.slow
def test_live_on_verilator_streams_bit_exact_frames_with_no_drops(tmp_path: object) -> None:
    r = run_live("--device", "verilator", "--camera", "ov7670", "--scene", "demo", "--frames", "3",
                 "--json-lines", "--mcap", str(tmp_path / "out.mcap"))
    assert r.returncode == 0, r.stderr
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert [x["frame"] for x in lines] == [0, 1, 2]
    assert all(x["bit_exact"] and x["dropped"] == 0 and not x["errors"] for x in lines)
    assert all(x["range_rel_err_median"] <= 0.001 and x["returned_fraction"] >= 0.95 for x in lines)


def test_alternate_laser_frames_have_the_unlit_frame_before_them_subtracted() -> None:
    """ALTERNATE: lit, unlit, lit, ... from the first VSYNC; each unlit frame is kept and subtracted from the
    lit frame after it (the first lit frame has none before it), and every packet says which it was."""
    from plazer.gateware.laser import LaserMode

    fmt = PixelFormat.RGB565
    rng = np.random.default_rng(9)
    scene = rng.integers(0, 60, (12, 20, 3), dtype=np.uint8)
    scene[1:3, 12:16, 0] = 240  # a lamp brighter than the line
    frames = []
    for k in range(5):
        f = scene.copy()
        if k % 2 == 0:  # lit
            f[4 + k % 3, :, 0] = np.maximum(f[4 + k % 3, :, 0], 200)
        frames.append(sensor_bytes(f, fmt))
    got = K.PacketReader().feed(run_amaranth(TIMING, frames, CONFIG, fmt=fmt, laser=LaserMode.ALTERNATE,
                                             background=True))
    assert [p.frame for p in got] == [0, 1, 2, 3, 4]
    lit, sub = K.FLAG_LASER_LIT, K.FLAG_BACKGROUND_SUBTRACTED
    assert [p.flags for p in got] == [lit, 0, lit | sub, 0, lit | sub]
    rgb = [dvp_pixels(d, fmt) for d in frames]
    for k, p in enumerate(got):
        bg = rgb[k - 1] if p.background_subtracted else None
        (exp,) = model.process_windows(rgb[k], CONFIG, background=bg)
        assert np.array_equal(p.windows[0].columns, exp.columns) and np.array_equal(p.windows[0].rows, exp.rows)
    assert (got[2].windows[0].columns[12:16] != got[0].windows[0].columns[12:16]).all()  # the lamp is gone


def test_laser_on_frames_say_so_and_nothing_is_subtracted() -> None:
    fmt = PixelFormat.RGB565
    data = [sensor_bytes(lined(k), fmt) for k in range(2)]
    got = K.PacketReader().feed(run_amaranth(TIMING, data, CONFIG, fmt=fmt, background=True))
    assert [p.flags for p in got] == [K.FLAG_LASER_LIT] * 2
    exp = model.process(dvp_pixels(data[1], fmt), CONFIG)
    assert np.array_equal(got[1].windows[0].columns, exp.columns)
