"""The command line's contract: shared options, ``--device``, exit codes, one-line errors, plain help texts.

Bad input is exit code 2 with one line on stderr whatever the value (property tests over the whole float range
of every numeric option), found before anything is written; a closed stdout ends quietly.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from plazer import __version__, cli, devices, spec
from plazer.commands import options

REPO = Path(__file__).resolve().parent.parent


def _run(argv: list[str], capfd: pytest.CaptureFixture) -> tuple[int, str, str]:
    rc = cli.main(argv)
    out, err = capfd.readouterr()
    return rc, out, err


def _one_line_error(err: str) -> bool:
    return err.count("\n") == 1 and ": error: " in err and "Traceback" not in err


@pytest.fixture
def line_image(tmp_path: Path) -> Path:
    """A small frame with a bright red line on row 10: fast through the model."""
    img = np.full((24, 32, 3), 10, np.uint8)
    img[9:12, :, 0] = np.array([120, 250, 120], np.uint8)[:, None]
    p = tmp_path / "line.npy"
    np.save(p, img)
    return p


# ----------------------------------------------------------------------------------------------------------------
# The acceptance commands, in their own process (the installed entry point, no traceback anywhere)


def _plazer(*argv: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "plazer", *argv], capture_output=True, text=True, timeout=300,
                          cwd=cwd)


def test_detect_sigma_1e_200_exits_2_without_traceback(line_image: Path) -> None:
    r = _plazer("detect", str(line_image), "--sigma", "1e-200")
    assert r.returncode == 2 and r.stdout == ""
    assert _one_line_error(r.stderr) and "--sigma" in r.stderr


def test_detect_out_with_a_folder_where_a_file_goes_exits_2(line_image: Path, tmp_path: Path) -> None:
    o = tmp_path / "o"
    (o / "columns.csv").mkdir(parents=True)
    (o / "columns.csv" / "keep.txt").write_text("mine\n")
    r = _plazer("detect", str(line_image), "--out", str(o))
    assert r.returncode == 2 and _one_line_error(r.stderr) and "columns.csv" in r.stderr
    assert sorted(p.name for p in o.rglob("*")) == ["columns.csv", "keep.txt"]


def _snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_detect_with_a_bad_calibration_leaves_out_exactly_as_it_was(line_image: Path, tmp_path: Path) -> None:
    import cv2

    good = tmp_path / "good.png"
    cv2.imwrite(str(good), np.load(line_image)[:, :, ::-1])
    line_image = good
    d = tmp_path / "D"
    r = _plazer("detect", str(line_image), "--out", str(d), "--threshold", "30", "--min-weight", "5")
    assert r.returncode == 0, r.stderr
    (d / "notes.txt").write_text("the user's own file\n")
    before = _snapshot(d)
    assert {"columns.csv", "rows.csv", "overlay.png", "notes.txt"} <= before.keys()
    bad = tmp_path / "bad.yml"
    bad.write_text("format: plazer-calibration\nversion: 1\nimage_size: {width: 32, height: 24}\n"
                   "camera: {fx: nope, fy: 1, cx: 1, cy: 1, dist: [0, 0, 0, 0, 0]}\n")
    r = _plazer("detect", str(line_image), "--out", str(d), "--calibration", str(bad))
    assert r.returncode == 2 and _one_line_error(r.stderr) and "bad.yml" in r.stderr
    assert _snapshot(d) == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging folder left


@pytest.mark.parametrize("device", ["verilator", "amaranth"])
def test_sim_vcd_in_a_missing_folder_exits_2(device: str, line_image: Path) -> None:
    r = _plazer("sim", str(line_image), "--device", device, "--vcd", "/nonexistent/x.vcd")
    assert r.returncode == 2 and _one_line_error(r.stderr) and "--vcd" in r.stderr


def test_sim_vcd_that_is_a_folder_exits_2(line_image: Path, tmp_path: Path) -> None:
    r = _plazer("sim", str(line_image), "--device", "amaranth", "--vcd", str(tmp_path))
    assert r.returncode == 2 and _one_line_error(r.stderr) and "is a folder" in r.stderr


def test_version_is_the_one_in_pyproject() -> None:
    text = (REPO / "pyproject.toml").read_text()
    want = re.search(r'^version = "([^"]+)"', text, re.M).group(1)
    r = _plazer("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"plazer {want}" and __version__ == want


def test_a_closed_stdout_ends_quietly(tmp_path: Path) -> None:
    """``plazer detect --video ... --json | head -1``: no BrokenPipeError traceback, no message."""
    import cv2

    video = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (32, 24))
    for i in range(200):
        f = np.full((24, 32, 3), 10, np.uint8)
        f[5 + i % 10, :, 2] = 250  # BGR: red
        w.write(f)
    w.release()
    cmd = f"{sys.executable} -m plazer detect --video {video} --json | head -1"
    r = subprocess.run(cmd, shell=True, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0  # head's
    assert json.loads(r.stdout)["type"] == "frame"
    assert r.stderr == ""


# ----------------------------------------------------------------------------------------------------------------
# Every numeric option over the whole float range: exit 2 with one line, or a value inside its declared range

# (command line before the option, option, kind, (lo, hi) the value must lie in once accepted)
NUMERIC_OPTIONS: list[tuple[list[str], str, str, tuple[float, float]]] = []
for _verb in (["detect", "x.png"], ["demo"], ["sim", "x.png"],
              ["calibrate", "laser", "x.png", "--calibration", "c.yml"],
              ["calibrate", "wall", "--upstream-yml", "u.yml"]):
    NUMERIC_OPTIONS += [
        (_verb, "--taps", "int", (spec.MIN_TAPS, spec.MAX_TAPS)),
        (_verb, "--sigma", "float", (options.SIGMA_MIN, options.SIGMA_MAX)),
        (_verb, "--threshold", "int", (0, spec.THRESHOLD_MAX)),
        (_verb, "--min-weight", "int", (0, options.MIN_WEIGHT_MAX)),
    ]
NUMERIC_OPTIONS += [
    (["detect", "--video", "v.avi"], "--max-frames", "int", (1, math.inf)),
    (["detect"], "--camera", "int", (0, math.inf)),
    (["demo"], "--seed", "int", (0, math.inf)),
    (["sim", "--scene", "demo"], "--seed", "int", (0, math.inf)),
    (["sim", "--scene", "demo"], "--device-taps", "int", (spec.MIN_TAPS, spec.MAX_TAPS)),
    (["calibrate", "camera", "x.png", "--pattern", "9x6"], "--square", "float", (0, 1e9)),
    (["calibrate", "camera", "x.png", "--pattern", "9x6", "--square", "20"], "--subpix-eps", "float", (0, 10)),
    (["calibrate", "camera", "x.png", "--pattern", "9x6", "--square", "20"], "--min-views", "int", (3, 10000)),
    (["calibrate", "camera", "x.png", "--pattern", "7x7", "--square", "20"], "--marker", "float", (0, 1e9)),
    (["calibrate", "laser", "x.png", "--calibration", "c.yml"], "--inlier-mm", "float", (0, 1e9)),
    (["calibrate", "laser", "x.png", "--calibration", "c.yml"], "--wall-distance", "float", (0, 1e9)),
    (["calibrate", "wall", "x.png", "--baseline", "50"], "--distances", "float", (0, 1e9)),
    (["calibrate", "wall", "x.png", "--distances", "500"], "--baseline", "float", (0, 1e9)),
    (["build", "--board", "ulx3s-85f"], "--freq", "float", (1, 1000)),
    (["build", "--board", "ulx3s-85f"], "--baud", "int", (300, 100_000_000)),
    (["build", "--board", "ulx3s-85f"], "--taps", "int", (spec.MIN_TAPS, spec.MAX_TAPS)),
    (["build", "--board", "ulx3s-85f"], "--seed", "int", (0, 2**31 - 1)),
    (["synth"], "--taps", "int", (spec.MIN_TAPS, spec.MAX_TAPS)),
    (["synth"], "--seed", "int", (0, 2**31 - 1)),
    (["bench"], "--reps", "int", (1, 1_000_000)),
    (["regs", "watch", "STATUS"], "--interval", "float", (0, 3600)),
    (["regs", "watch", "STATUS"], "--count", "int", (1, math.inf)),
]

# Text as a user could type it: every float (NaN, infinities, subnormals, huge), ints of any size, and odd forms.
VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(allow_nan=True, allow_infinity=True).map(str),
    st.integers(min_value=-(2**80), max_value=2**80).map(str),
    st.sampled_from(["nan", "-nan", "inf", "-inf", "1e-200", "-0", "0", "1e3", "0x10", "7.0", "", " ", "1_0",
                     "NaN", "Infinity", "3", "15", "1.5"]),
)


@functools.lru_cache(maxsize=1)
def _parser() -> argparse.ArgumentParser:
    return cli.build_parser()  # parse_args keeps no state between calls


def _dest(parser: argparse.ArgumentParser, argv: list[str], opt: str) -> str:
    for a in _subparser(parser, argv)._actions:
        if opt in a.option_strings:
            return a.dest
    raise AssertionError(f"{opt} not found for {argv}")


def _subparser(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.ArgumentParser:
    p = parser
    for word in argv:
        sub = next((a for a in p._actions if isinstance(a, argparse._SubParsersAction)), None)
        if sub is None or word not in sub.choices:
            break
        p = sub.choices[word]
    return p


@pytest.mark.parametrize(("argv", "opt", "kind", "bounds"), NUMERIC_OPTIONS,
                         ids=[f"{' '.join(a[:2])} {o}" for a, o, _, _ in NUMERIC_OPTIONS])
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=VALUES)
def test_numeric_option_is_refused_in_one_line_or_in_range(argv: list[str], opt: str, kind: str,
                                                           bounds: tuple[float, float], value: str) -> None:
    parser = _parser()
    try:
        args = parser.parse_args([*argv, f"{opt}={value}"])
    except cli.UsageError as e:
        msg = f"{e.prog}: error: {e}"
        assert "\n" not in msg and opt in msg
        return
    v = getattr(args, _dest(parser, argv, opt))
    v = v[0] if isinstance(v, list) else v
    assert isinstance(v, int if kind == "int" else float) and not isinstance(v, bool)
    assert math.isfinite(v) and bounds[0] <= v <= bounds[1], (opt, value, v)
    if opt in ("--taps", "--device-taps"):
        assert v % 2 == 1


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(opt=st.sampled_from(["--taps", "--sigma", "--threshold", "--min-weight"]), value=VALUES)
def test_detect_end_to_end_any_value(opt: str, value: str, line_image: Path, tmp_path: Path,
                                     capfd: pytest.CaptureFixture) -> None:
    """Through ``main``: exit 0 with a result, or exit 2 with one line; never a traceback or another code."""
    rc, out, err = _run(["detect", str(line_image), "--json", f"{opt}={value}"], capfd)
    if rc == 0:
        assert json.loads(out)["columns"] == 32 and err == ""
    else:
        assert rc == 2 and out == "" and _one_line_error(err), (opt, value, rc, err)


@pytest.mark.parametrize("bad", ["300,0,0", "1,2", "a,b,c", "-1,0,0", "ir", "1e3,0,0", ""])
def test_channel_weights_refused(bad: str, line_image: Path, capfd: pytest.CaptureFixture) -> None:
    rc, out, err = _run(["detect", str(line_image), f"--channel={bad}"], capfd)
    assert rc == 2 and out == "" and _one_line_error(err) and "--channel" in err


# ----------------------------------------------------------------------------------------------------------------
# One set of pipeline options, the same everywhere

PIPELINE_FLAGS = ("--taps", "--sigma", "--threshold", "--min-weight", "--weight-mode", "--binary",
                  "--segment-mode", "--segment", "--all-segments")


@pytest.mark.parametrize("argv", [["detect"], ["demo"], ["sim"], ["calibrate", "laser"], ["calibrate", "wall"]])
def test_every_verb_has_the_same_pipeline_flags(argv: list[str]) -> None:
    p = _subparser(cli.build_parser(), argv)
    flags = {s for a in p._actions for s in a.option_strings}
    assert set(PIPELINE_FLAGS) <= flags
    assert {"--device", "--backend"} <= flags


def test_segment_and_weight_spellings_mean_the_same(line_image: Path) -> None:
    p = cli.build_parser()
    a = p.parse_args(["detect", str(line_image), "--all-segments", "--binary"])
    b = p.parse_args(["detect", str(line_image), "--segment", "all", "--weight-mode", "binary"])
    c = p.parse_args(["detect", str(line_image), "--segment-mode", "all", "--weight-mode", "binary"])
    cfgs = [options.pipeline_config(x) for x in (a, b, c)]
    assert cfgs[0] == cfgs[1] == cfgs[2]
    assert cfgs[0].segment_mode is spec.SegmentMode.ALL and cfgs[0].weight_mode is spec.WeightMode.BINARY
    assert cfgs[0].min_weight == options.BINARY_MIN_WEIGHT  # a binary weight counts pixels


def test_device_and_backend_are_one_option(line_image: Path, capfd: pytest.CaptureFixture) -> None:
    for flag in ("--device", "--backend"):
        rc, out, err = _run(["detect", str(line_image), "--json", flag, "model"], capfd)
        assert rc == 0 and json.loads(out)["backend"] == "model", err


def test_unavailable_verilator_names_the_package(monkeypatch: pytest.MonkeyPatch, line_image: Path,
                                                 capfd: pytest.CaptureFixture) -> None:
    import dataclasses

    devices.names()  # load the plugins
    real = devices._REGISTRY["verilator"]
    monkeypatch.setitem(devices._REGISTRY, "verilator", dataclasses.replace(real, available=lambda: False))
    rc, out, err = _run(["detect", str(line_image), "--device", "verilator"], capfd)
    assert rc == 2 and _one_line_error(err)
    assert "pip install 'plazer[build]'" in err


# ----------------------------------------------------------------------------------------------------------------
# Help texts: plain words


def _all_help() -> dict[str, str]:
    parser = cli.build_parser()
    texts = {"plazer": parser.format_help()}

    def walk(p: argparse.ArgumentParser, name: str) -> None:
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for word, sub in a.choices.items():
                    texts[f"{name} {word}"] = sub.format_help()
                    walk(sub, f"{name} {word}")

    walk(parser, "plazer")
    return texts


def test_help_texts_are_plain_words() -> None:
    texts = _all_help()
    assert {"plazer demo", "plazer detect", "plazer sim", "plazer calibrate camera", "plazer build"} <= texts.keys()
    for name, text in texts.items():
        for bad in ("``", ":func:", ":mod:", ":class:", ":data:", ":meth:", "issue", "TODO"):
            assert bad not in text, (name, bad)
        assert not re.search(r"\bplan(ned|ning|s)?\b", text), name


@pytest.mark.parametrize("sigma", [1e-200, 5e-324, 1e-170])
def test_tiny_sigma_is_a_config_error_in_the_library_too(sigma: float) -> None:
    from plazer.errors import ConfigError
    from plazer.model import Config

    with pytest.raises(ConfigError, match="sigma"):
        Config.from_sigma(sigma, 7)


# ----------------------------------------------------------------------------------------------------------------
# Paths: a folder where a file belongs, an output that cannot be written. Exit 2, one line, nothing written.


def _path_cases(t: Path, img: Path) -> list[tuple[str, list[str], str]]:
    f = t / "plain-file"
    d = t / "a-folder"
    cal = ["--calibration"]
    return [
        ("detect image folder", ["detect", str(d)], "directory"),
        ("detect background folder", ["detect", str(img), "--background", str(d)], "directory"),
        ("detect video folder", ["detect", "--video", str(d)], "directory"),
        ("detect calibration folder", ["detect", str(img), *cal, str(d)], str(d)),
        ("detect out under a file", ["detect", str(img), "--out", str(f / "o")], "not a folder"),
        ("detect out is a file", ["detect", str(img), "--out", str(f)], "not a folder"),
        ("demo out under a file", ["demo", "--out", str(f / "o")], "not a folder"),
        ("demo calibration folder", ["demo", *cal, str(d)], str(d)),
        ("sim image folder", ["sim", str(d), "--device", "amaranth"], "directory"),
        ("sim vcd under a file", ["sim", str(img), "--device", "amaranth", "--vcd", str(f / "x.vcd")], "--vcd"),
        ("calibrate camera image folder", ["calibrate", "camera", str(d), "--pattern", "9x6", "--square", "25",
                                           "--out", str(t / "c.yml")], str(d)),
        ("calibrate camera out folder", ["calibrate", "camera", str(img), "--pattern", "9x6", "--square", "25",
                                         "--out", str(d)], "is a folder"),
        ("calibrate camera out under a file", ["calibrate", "camera", str(img), "--pattern", "9x6", "--square",
                                               "25", "--out", str(f / "c.yml")], "--out"),
        ("calibrate camera plots under a file", ["calibrate", "camera", str(img), "--pattern", "9x6", "--square",
                                                 "25", "--out", str(t / "c.yml"), "--plots", str(f / "p")],
         "--plots"),
        ("calibrate laser calibration folder", ["calibrate", "laser", str(img), *cal, str(d), "--wall-distance",
                                                "500"], str(d)),
        ("calibrate wall upstream folder", ["calibrate", "wall", "--upstream-yml", str(d), "--out",
                                            str(t / "c.yml")], str(d)),
        ("bench write folder", ["bench", "--write", str(d)], "is a folder"),
        ("bench write under a file", ["bench", "--write", str(f / "b.md")], "--write"),
        ("build out is a file", ["build", "--board", "de1-soc", "--out", str(f)], "not a folder"),
        ("synth workdir is a file", ["synth", "--workdir", str(f)], "not a folder"),
    ]


_CASE_IDS = [c[0] for c in _path_cases(Path("t"), Path("i"))]


@pytest.mark.parametrize("case", _CASE_IDS)
def test_bad_paths_exit_2_before_writing(case: str, line_image: Path, tmp_path: Path,
                                         capfd: pytest.CaptureFixture) -> None:
    (tmp_path / "plain-file").write_text("x\n")
    (tmp_path / "a-folder").mkdir()
    argv, needle = next((a, n) for c, a, n in _path_cases(tmp_path, line_image) if c == case)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    rc, out, err = _run(argv, capfd)
    assert rc == 2 and _one_line_error(err), (case, rc, err)
    assert needle in err, (case, err)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_progress_off_a_terminal_is_a_line_per_tenth() -> None:
    import io

    from plazer.progress import Progress

    buf = io.StringIO()
    with Progress(1000, "amaranth sim", "words", file=buf) as p:
        for done in range(0, 1001, 7):
            p.update_to(done)
        p.update_to(1000)
    lines = buf.getvalue().splitlines()
    assert [int(x.split(":")[1].split("%")[0]) for x in lines] == list(range(10, 101, 10))
    assert all(x.startswith("amaranth sim: ") and "words" in x for x in lines)
    assert "left" in lines[0] and "left" not in lines[-1]
