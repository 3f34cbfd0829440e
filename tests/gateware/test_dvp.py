"""The camera input against the sensor model: bit-exact pixels, measured sizes, drops and clock crossings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from plazer.sim.dvp import run_dvp
from plazer.sim.sensor import OV5640_720P, OV5640_1080P, OV7670_VGA, SensorTiming

from plazer.pixelformat import PixelFormat, dvp_pixels, sensor_bytes

SMALL = SensorTiming(10, 4, h_blank=3, vsync_lines=1, back_lines=1, front_lines=1)


def frames(n: int, timing: SensorTiming = SMALL, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (timing.height, timing.width, 3), dtype=np.uint8) for _ in range(n)]


def expected(rgb: list[np.ndarray], fmt: PixelFormat, swap: bool) -> list[np.ndarray]:
    return [dvp_pixels(sensor_bytes(f, fmt, swap), fmt, swap) for f in rgb]


@settings(max_examples=12, deadline=None)
@given(fmt=st.sampled_from(list(PixelFormat)), swap=st.booleans(), ready=st.floats(0.5, 1.0),
       seed=st.integers(0, 1000))
def test_pixels_are_bit_exact_with_the_model_under_stalls(fmt: PixelFormat, swap: bool, ready: float,
                                                          seed: int) -> None:
    rgb = frames(2, seed=seed)
    run = run_dvp(SMALL, [sensor_bytes(f, fmt, swap) for f in rgb], fmt=fmt, swap=swap, ready=ready, seed=seed)
    assert run.lines_ok == [True, True]
    assert all(np.array_equal(a, b) for a, b in zip(run.frames, expected(rgb, fmt, swap), strict=True))
    assert run.registers["dropped"] == 0 and run.registers["frames"] == 2


def test_rgb565_widens_full_scale_to_full_scale_and_yuv_gives_y() -> None:
    white = np.full((1, 2, 3), 255, np.uint8)
    assert (dvp_pixels(sensor_bytes(white, PixelFormat.RGB565), PixelFormat.RGB565) == 255).all()
    grey = np.full((1, 2, 3), 77, np.uint8)
    uyvy = sensor_bytes(grey, PixelFormat.YUV422, True)
    assert uyvy.tolist() == [[128, 77, 128, 77]]  # U Y V Y: grey has no chroma, Y = 77 (weights sum to 256)
    assert (dvp_pixels(uyvy, PixelFormat.YUV422, True) == 77).all()
    assert sensor_bytes(np.array([[[255, 0, 0]]], np.uint8), PixelFormat.RGB565).tolist() == [[0xF8, 0x00]]


@pytest.mark.parametrize("pclk_ns,sync_ns", [(25, 4), (10, 7), (4, 7), (3, 5.9)],
                         ids=["pclk-much-slower", "pclk-slower", "pclk-faster", "pclk-near-limit"])
def test_clock_crossing_at_any_ratio_keeps_every_frame(pclk_ns: float, sync_ns: float) -> None:
    """A pixel takes two PCLKs, so the pipeline keeps up while its clock is faster than half of PCLK."""
    rgb = frames(3)
    fmt = PixelFormat.YUV422
    run = run_dvp(SMALL, [sensor_bytes(f, fmt) for f in rgb], fmt=fmt, pclk_ns=pclk_ns, sync_ns=sync_ns)
    assert all(np.array_equal(a, b) for a, b in zip(run.frames, expected(rgb, fmt, False), strict=True))
    r = run.registers
    assert (r["frames"], r["dropped"], r["overflow"], r["size_mismatch"]) == (3, 0, 0, 0)
    assert (r["width"], r["height"]) == (SMALL.width, SMALL.height)
    assert abs(r["frame_period"] - SMALL.frame_pclks * pclk_ns / sync_ns) <= 1


@pytest.mark.parametrize("ready", [[0.2, 0.2, 1, 1, 1], [0, 0, 1, 1, 1]], ids=["slow", "stuck"])
def test_a_pipeline_too_slow_for_the_sensor_drops_frames_and_recovers(ready: list[float]) -> None:
    """PCLK 4 ns (a pixel every 8 ns), pipeline 7 ns taking one pixel in five (or none): the FIFO overflows.

    Stuck, the FIFO is still full when the next frame starts: that frame is lost before its first pixel and
    the VSYNC marker still counts it.
    """
    rgb = frames(5)
    fmt = PixelFormat.RGB565
    run = run_dvp(SMALL, [sensor_bytes(f, fmt) for f in rgb], fmt=fmt, pclk_ns=4, sync_ns=7,
                  ready=ready, fifo_depth=16)
    r = run.registers
    assert r["overflow"] == 1 and r["dropped"] >= 2
    assert r["size_mismatch"] == 0  # a frame cut by the FIFO says nothing about the sensor
    assert r["frames"] + r["dropped"] == 5
    # the frames after the stall come through whole and exact: nothing locked up
    assert run.lines_ok[-3:] == [True] * 3
    assert all(np.array_equal(a, b) for a, b in zip(run.frames[-3:], expected(rgb, fmt, False)[-3:]))


def test_a_frame_the_pipeline_cannot_take_is_dropped_whole_and_counted() -> None:
    rgb = frames(4)
    fmt = PixelFormat.RGB565
    run = run_dvp(SMALL, [sensor_bytes(f, fmt) for f in rgb], accept=[True, False, False, True])
    exp = expected(rgb, fmt, False)
    assert len(run.frames) == 2
    assert np.array_equal(run.frames[0], exp[0]) and np.array_equal(run.frames[1], exp[3])
    assert (run.registers["frames"], run.registers["dropped"], run.registers["overflow"]) == (2, 2, 0)


@pytest.mark.parametrize("shape", [(4, 12), (5, 10), (3, 8)], ids=["wider", "taller", "smaller"])
def test_a_frame_of_the_wrong_size_sets_the_sticky_error_and_the_next_frame_resynchronises(shape: tuple) -> None:
    fmt = PixelFormat.RGB565
    wrong = SensorTiming(shape[1], shape[0], 3, 1, 1, 1)
    bad = [sensor_bytes(f, fmt) for f in frames(1, wrong)]
    good = [sensor_bytes(f, fmt) for f in frames(2, SMALL, seed=3)]
    run = run_dvp(SMALL, bad + good, fmt=fmt, width=SMALL.width, height=SMALL.height)
    assert run.registers["size_mismatch"] == 1
    assert (run.registers["width"], run.registers["height"]) == (SMALL.width, SMALL.height)  # the last frame's
    assert run.lines_ok[1:] == [True, True]
    assert all(np.array_equal(a, dvp_pixels(b, fmt)) for a, b in zip(run.frames[1:], good, strict=True))


def test_sensor_modes_pclk_is_under_the_dvp_maximum() -> None:
    assert OV7670_VGA.frame_lines == 510 and OV7670_VGA.line_pclks == 784 * 2
    assert round(OV7670_VGA.pclk_hz(30) / 1e4) == 2399  # 23.99 MHz from a 24 MHz XCLK
    assert round(OV5640_720P.pclk_hz(30) / 1e4) == 8400
    assert round(OV5640_1080P.pclk_hz(15) / 1e4) == 8400
    assert max(OV5640_720P.pclk_hz(30), OV5640_1080P.pclk_hz(15)) < 96e6


def test_raw8_takes_the_red_sites_and_measures_their_grid() -> None:
    """RGGB bytes (GRBG with swap): every other byte of every other line is a pixel, the red channel."""
    timing = SensorTiming(12, 6, h_blank=3, vsync_lines=1, back_lines=1, front_lines=1, bytes_per_pixel=1)
    rgb = frames(2, timing, seed=4)
    for swap in (False, True):
        data = [sensor_bytes(f, PixelFormat.RAW8_RED, swap) for f in rgb]
        assert data[0].shape == (6, 12)
        run = run_dvp(timing, data, fmt=PixelFormat.RAW8_RED, swap=swap, ready=0.7, seed=2)
        exp = expected(rgb, PixelFormat.RAW8_RED, swap)
        assert exp[0].shape == (3, 6, 3) and np.array_equal(exp[0][..., 0], rgb[0][0::2, int(swap)::2, 0])
        assert all(np.array_equal(a, b) for a, b in zip(run.frames, exp, strict=True))
        r = run.registers
        assert (r["frames"], r["width"], r["height"], r["size_mismatch"]) == (2, 6, 3, 0)
    short = sensor_bytes(rgb[0], PixelFormat.RAW8_RED)[:4]  # two red-site lines, not three
    assert run_dvp(timing, [short], fmt=PixelFormat.RAW8_RED).registers["size_mismatch"] == 1
