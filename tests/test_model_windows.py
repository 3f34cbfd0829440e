"""Frame geometry (the build parameter) and measurement windows in the model: the fast path against the
plain transcription of the spec, the position formats, and the checks a build applies."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plazer.sim.frames import lined_frame
from plazer.sim.strategies import windows as windows_for

from plazer import model, spec
from plazer.errors import ConfigError, FrameError
from plazer.spec import Geometry, Window, WindowAxis

pytestmark = pytest.mark.usefixtures("fast_path")  # every test over both fast paths


configs = st.builds(
    lambda sigma, taps, thr, mw, wm, sm: model.Config.from_sigma(
        sigma, taps=taps, threshold=thr, min_weight=mw, weight_mode=wm, segment_mode=sm),
    sigma=st.floats(0.5, 2.5),
    taps=st.sampled_from([3, 5, 7]),
    thr=st.integers(0, 120),
    mw=st.integers(0, 200),
    wm=st.sampled_from(list(spec.WeightMode)),
    sm=st.sampled_from(list(spec.SegmentMode)),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), cfg=configs, height=st.integers(1, 30), width=st.integers(1, 30),
       seed=st.integers(0, 2**31))
def test_windows_fast_path_is_the_spec(data: st.DataObject, cfg: model.Config, height: int, width: int,
                                       seed: int) -> None:
    frame = lined_frame(np.random.default_rng(seed), height, width)
    wins = data.draw(windows_for(width, height))
    got = model.process_windows(frame, cfg, wins)
    exp = model.process_windows_reference(frame, cfg, wins)
    on = [w for w in wins if w.on]
    assert len(got) == len(exp) == len(on)
    for g, e, w in zip(got, exp, on):
        assert g.window == e.window == w
        assert g == e, f"window {w}\ncols {g.columns}\n  vs {e.columns}\nrows {g.rows}\n  vs {e.rows}"
        assert len(g.columns) == (w.x1 - w.x0 if w.has_cols else 0)
        assert len(g.rows) == (w.y1 - w.y0 if w.has_rows else 0)


def test_full_window_is_process() -> None:
    frame = lined_frame(np.random.default_rng(3), 40, 50)
    cfg = model.Config(threshold=50)
    (whole,) = model.process_windows(frame, cfg)
    assert whole.window == Window.full(50, 40)
    assert whole == model.process(frame, cfg)


def test_pixels_outside_a_window_weigh_nothing() -> None:
    """A strong line outside the window must not pull the window's centroid; one inside must be found."""
    f = np.zeros((60, 40, 3), np.uint8)
    f[10:13, :, 0] = 250  # strong line above the window
    f[40:42, :, 0] = 120  # weak line inside it
    cfg = model.Config.from_sigma(1.0, 3, threshold=20, min_weight=1, segment_mode=spec.SegmentMode.ALL)
    (inside,) = model.process_windows(f, cfg, [Window(0, 30, 40, 60, WindowAxis.COLS)])
    whole = model.process(f, cfg)
    px = inside.column_rows()[5:35]
    assert np.allclose(px, 40.5, atol=0.05)
    assert not np.allclose(whole.column_rows()[5:35], 40.5, atol=1.0)
    assert len(inside.rows) == 0


def test_strongest_segment_is_per_window() -> None:
    """Two vertical lines: the glare-strong one wins the whole frame, each half-window finds its own."""
    f = np.zeros((30, 80, 3), np.uint8)
    f[:, 20:22, 0] = 120
    f[:, 60:63, 0] = 250
    cfg = model.Config.from_sigma(1.0, 3, threshold=20, min_weight=1)
    left, right = model.process_windows(f, cfg, [Window(0, 0, 40, 30, WindowAxis.ROWS),
                                                 Window(40, 0, 80, 30, WindowAxis.ROWS)])
    whole = model.process(f, cfg)
    assert np.allclose(left.row_columns()[2:-2], 20.5, atol=0.05)
    assert np.allclose(right.row_columns()[2:-2], 61.0, atol=0.05)
    assert np.allclose(whole.row_columns()[2:-2], 61.0, atol=0.05)


@pytest.mark.parametrize("segment", list(spec.SegmentMode))
@pytest.mark.parametrize("win", [Window(5, 0, 25, 11), Window(5, 11, 25, 30), Window(0, 9, 30, 12),
                                 Window(7, 0, 8, 30), Window(5, 0, 25, 30, WindowAxis.ROWS)])
def test_windows_through_lit_rows_equal_plain_spec(segment: spec.SegmentMode, win: Window) -> None:
    """Full-width strokes, so a window's first and last columns are lit in the same rows, and windows whose
    top or bottom edge cuts a group of lit rows (its last row then lit): each against the plain spec."""
    f = np.zeros((30, 30, 3), np.uint8)
    f[9:12, :, 0] = 200  # a stroke across the frame
    f[14, :, 0] = 120  # a weaker one close below: its own group of lit rows, and a second run per column
    f[20:23, 3:27, 0] = [[200], [90], [200]]  # two equal runs per column, a dark-ish row between them
    cfg = model.Config.from_sigma(1.0, 3, threshold=40, min_weight=1, segment_mode=segment)
    assert model.process_windows(f, cfg, [win]) == model.process_windows_reference(f, cfg, [win])


@pytest.mark.parametrize("size, frac", [((640, 480), 6), ((1024, 1024), 6), ((1280, 720), 5), ((960, 1280), 5),
                                        ((2048, 16), 5), ((2049, 16), 4), ((4096, 4096), 4), ((16, 4096), 4)])
def test_position_format_follows_the_largest_dimension(size: tuple, frac: int) -> None:
    g = Geometry(*size)
    assert g.pos_frac_bits == frac and g.pos_int_bits + frac == spec.POS_BITS
    assert (max(size) - 1) * g.pos_scale < spec.POS_NO_RETURN
    # the largest weighted mean (every weight on the last index) is representable and not the sentinel
    n = max(size)
    pos = model.positions_from_sums([spec.WEIGHT_MAX], [spec.WEIGHT_MAX * (n - 1)], 0, g.pos_frac_bits)
    assert pos[0] == (n - 1) << frac


def test_sum_widths_hold_the_worst_frame() -> None:
    g = Geometry(1920, 1080)
    assert g.s0_col_bits == (255 * 1080).bit_length() and g.s0_row_bits == (255 * 1920).bit_length()
    assert 255 * sum(range(1080)) < 1 << g.s1_col_bits and 255 * sum(range(1920)) < 1 << g.s1_row_bits
    assert g.min_weight_bits == g.s0_row_bits and g.index_bits == 11
    d = spec.DEFAULT_GEOMETRY
    assert (d.s0_col_bits, d.s1_col_bits, d.s0_row_bits, d.s1_row_bits, d.min_weight_bits) == (17, 25, 18, 26, 18)


def test_geometry_for_keeps_the_default_format_when_the_frame_fits() -> None:
    assert spec.geometry_for(640, 480) is spec.DEFAULT_GEOMETRY
    assert spec.geometry_for(1, 1) is spec.DEFAULT_GEOMETRY
    assert spec.geometry_for(1280, 720) == Geometry(1280, 720)
    assert spec.geometry_for(641, 10) == Geometry(641, 10)


def test_large_frames_run_without_a_cap() -> None:
    rng = np.random.default_rng(5)
    for h, w in ((720, 1280), (1280, 960), (20, 4096)):
        frame = lined_frame(rng, h, w)
        p = model.process(frame, model.Config(threshold=60))
        assert p.frac_bits == Geometry(w, h).pos_frac_bits and p.columns.shape == (w,) and p.rows.shape == (h,)
    small = lined_frame(rng, 24, 20)
    cfg = model.Config(threshold=30, min_weight=1)
    big = model.process(small, cfg, geometry=Geometry(4096, 2160))
    ref = model.process_reference(small, cfg, geometry=Geometry(4096, 2160))
    assert big == ref and big.frac_bits == 4
    default = model.process(small, cfg)
    ok = default.columns != spec.POS_NO_RETURN
    # the same centroids with two fraction bits fewer: each within half its own unit of the exact mean
    assert ok.any() and np.all(np.abs(big.columns[ok].astype(int) * 4 - default.columns[ok]) <= 2)


@pytest.mark.parametrize("size", [(0, 10), (10, 0), (4097, 1), (1, 4097), (2.5, 4)])
def test_bad_geometry(size: tuple) -> None:
    with pytest.raises(ValueError, match="max_"):
        Geometry(*size)


def test_frame_larger_than_the_build() -> None:
    frame = np.zeros((100, 700, 3), np.uint8)
    with pytest.raises(ConfigError, match="700x100.*640x480"):
        model.process(frame, geometry=spec.DEFAULT_GEOMETRY)
    with pytest.raises(FrameError, match="4096x4096"):
        model.process(np.zeros((4097, 2, 3), np.uint8))
    with pytest.raises(ConfigError, match="min_weight"):
        model.process(np.zeros((8, 8, 3), np.uint8), model.Config(min_weight=1 << 18))
    assert model.process(np.zeros((8, 8, 3), np.uint8), model.Config(min_weight=1 << 18),
                         geometry=Geometry(1200, 8)).frac_bits == 5


def test_window_text() -> None:
    assert Window.parse("0,0,480,1280:rows") == Window(0, 0, 480, 1280, WindowAxis.ROWS)
    assert Window.parse(" 1, 2 ,3,4:both") == Window(1, 2, 3, 4, WindowAxis.BOTH)
    assert str(Window(1, 2, 3, 4, WindowAxis.COLS)) == "1,2,3,4:cols"
    for bad in ("0,0,4:rows", "0,0,4,4", "0,0,4,4:diag", "a,0,4,4:cols", "-1,0,4,4:cols", ""):
        with pytest.raises(ConfigError, match="X0,Y0,X1,Y1"):
            Window.parse(bad)


@pytest.mark.parametrize("win", [Window(0, 0, 11, 5), Window(0, 0, 10, 6), Window(5, 0, 5, 6),
                                 Window(0, 3, 10, 2), Window(-1, 0, 4, 4)])
def test_window_outside_the_frame_is_refused(win: Window) -> None:
    frame = np.zeros((5, 10, 3), np.uint8)
    with pytest.raises(ConfigError, match="window"):
        model.process_windows(frame, None, [win])
    with pytest.raises(ConfigError, match="window"):
        model.process_windows_reference(frame, None, [win])


def test_no_window_on_is_refused_and_off_windows_are_not_checked() -> None:
    frame = np.zeros((5, 10, 3), np.uint8)
    with pytest.raises(ConfigError, match="at least one window"):
        model.process_windows(frame, None, [Window(0, 0, 10, 5, WindowAxis.OFF)])
    got = model.process_windows(frame, None, [Window(0, 0, 99, 99, WindowAxis.OFF), Window(2, 1, 4, 3)])
    assert [p.window for p in got] == [Window(2, 1, 4, 3)]
    with pytest.raises(ConfigError, match="at most"):
        model.process_windows(frame, None, [Window.full(10, 5)] * (spec.MAX_WINDOWS + 1))


def test_positions_to_pixels_uses_the_format() -> None:
    p = model.Positions(np.array([40, spec.POS_NO_RETURN], np.uint16), np.zeros(0, np.uint16), frac_bits=4)
    assert p.column_rows()[0] == 2.5 and np.isnan(p.column_rows()[1])
    assert model.positions_to_pixels(np.array([40]), 5)[0] == 1.25
    assert p != model.Positions(p.columns, p.rows, frac_bits=6)
