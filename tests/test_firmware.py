"""Firmware checks that need only the native C compiler: the driver core's unit tests (ASan/UBSan) against
the register-window model, the C kernel-from-sigma against :func:`plazer.model.kernel_from_sigma`, and
``plazer-capture`` (image input, CSV output, errors and exit codes) over the fake simulation library.

Without a C compiler these skip, unless ``PLAZER_FIRMWARE_REQUIRED=1`` (set by ``nox -s firmware``, which
installs the toolchain first) turns a missing tool into a failure.
"""

from __future__ import annotations

import csv
import io
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plazer import model
from plazer.errors import ConfigError

FW = Path(__file__).resolve().parent.parent / "firmware"
BUILD = FW / "build"
REQUIRED = os.environ.get("PLAZER_FIRMWARE_REQUIRED") == "1"


def need(*tools: str) -> None:
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        if REQUIRED:
            pytest.fail(f"firmware toolchain incomplete: {missing} (run firmware/scripts/setup-toolchain.sh)")
        pytest.skip(f"needs {missing}")


def make(*targets: str, timeout: float = 600) -> subprocess.CompletedProcess:
    r = subprocess.run(["make", "--no-print-directory", "-C", str(FW), *targets], capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, f"make {' '.join(targets)} failed:\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return r


@pytest.fixture(scope="module")
def tool() -> Path:
    need("gcc", "make")
    make("tool")
    return BUILD / "plazer-capture"


def test_core_unit_tests_native_asan_ubsan() -> None:
    need("gcc", "make")
    r = make("test-native")
    last = r.stdout.strip().splitlines()[-1]
    passed, failed = (int(x.split()[0]) for x in last.split(", "))
    assert failed == 0 and passed > 900, r.stdout[-3000:]
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr


def sigma_cases(n: int = 400) -> list[tuple[float, int, int]]:
    rng = random.Random(5)
    cases = [(1.5, 7, 10), (0.3, 3, 6), (50.0, 15, 11), (1e-3, 5, 8), (2.0, 15, 12), (2.0, 15, 5), (1.0, 9, 7)]
    for _ in range(n):
        cases.append((rng.choice([rng.uniform(0.01, 12.0), round(rng.uniform(0.1, 4), 2)]),
                      rng.choice(range(3, 16, 2)), rng.randint(6, 11)))
    return cases


def expected_kernels(cases: list[tuple[float, int, int]]) -> list[str]:
    out = []
    for sigma, taps, shift in cases:
        try:
            out.append(" ".join(str(c) for c in model.kernel_from_sigma(sigma, taps, shift)))
        except ConfigError:
            out.append("error")
    return out


def run_sigma_table(cmd: list[str], cases: list[tuple[float, int, int]]) -> list[str]:
    stdin = "".join(f"{s!r} {t} {h}\n" for s, t, h in cases)
    r = subprocess.run(cmd, input=stdin, capture_output=True, text=True, timeout=300, check=True)
    return ["error" if line.startswith("error") else line for line in r.stdout.splitlines()]


def cases_and_expected() -> tuple[list[tuple[float, int, int]], list[str]]:
    cases = sigma_cases()
    return cases, expected_kernels(cases)


def test_kernel_from_sigma_matches_python_native() -> None:
    need("gcc", "make")
    make("sigma-native")
    cases, want = cases_and_expected()
    got = run_sigma_table([str(BUILD / "sigma_table")], cases)
    bad = [(c, g, w) for c, g, w in zip(cases, got, want, strict=True) if g != w]
    assert not bad, bad[:5]
    assert sum(w != "error" for w in want) > 300  # the sweep is mostly valid kernels, not just errors


# ---- plazer-capture over the fake simulation ------------------------------------------------------------------

def write_ppm(path: Path, frame: np.ndarray, comment: bool = True) -> None:
    h, w = frame.shape[:2]
    grey = frame.ndim == 2
    head = f"P{5 if grey else 6}\n{'# plazer test' + chr(10) if comment else ''}{w} {h}\n255\n".encode()
    path.write_bytes(head + np.ascontiguousarray(frame, dtype=np.uint8).tobytes())


def fake_expected(frame: np.ndarray, frame_count: int) -> tuple[list[int], list[int]]:
    """regmodel.c's committed positions (a function of the pixel bytes it received)."""
    h, w = frame.shape[:2]
    b = frame.reshape(-1).astype(np.int64)
    cols = [((int(b[3 * i]) | int(b[3 * i + 1]) << 8) ^ (frame_count * 7) ^ i) & 0xFFFF for i in range(w)]
    rows = [((int(b[3 * i * w + 2]) | i << 8) ^ (frame_count * 13)) & 0xFFFF for i in range(h)]
    return cols, rows


def parse_csv(text: str) -> dict:
    rows = list(csv.DictReader(io.StringIO(text)))
    out: dict = {}
    for r in rows:
        out.setdefault(int(r["frame"]), {"col": {}, "row": {}})[r["axis"]][int(r["index"])] = r
    return out


def run_tool(tool: Path, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(tool), *args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, **(env or {})})


def sim_arg() -> str:
    return f"sim:{BUILD / 'fake_sim.so'}"


def test_capture_ppm_pgm_raw(tool: Path, tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (7, 9, 3), dtype=np.uint8)
    write_ppm(tmp_path / "a.ppm", rgb)
    r = run_tool(tool, "-d", sim_arg(), "--stats", str(tmp_path / "a.ppm"))
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0] == "frame,file,axis,index,pos_fixed,pos_px"
    got = parse_csv(r.stdout)
    cols, rows = fake_expected(rgb, 1)
    assert [int(got[0]["col"][i]["pos_fixed"]) for i in range(9)] == cols
    assert [int(got[0]["row"][i]["pos_fixed"]) for i in range(7)] == rows
    for i in range(9):
        q = int(got[0]["col"][i]["pos_fixed"])
        px = got[0]["col"][i]["pos_px"]
        assert px == "" if q == 0xFFFF else abs(float(px) - q / 64) < 1e-9
    assert "stats frame=0 width=9 height=7" in r.stderr

    grey = rng.integers(0, 256, (4, 5), dtype=np.uint8)
    write_ppm(tmp_path / "g.pgm", grey, comment=False)
    r = run_tool(tool, "-d", sim_arg(), "--columns-only", "-o", str(tmp_path / "out.csv"), str(tmp_path / "g.pgm"))
    assert r.returncode == 0, r.stderr
    got = parse_csv((tmp_path / "out.csv").read_text())
    cols, _ = fake_expected(np.repeat(grey[:, :, None], 3, axis=2), 1)
    assert [int(got[0]["col"][i]["pos_fixed"]) for i in range(5)] == cols
    assert got[0]["row"] == {}

    frames = rng.integers(0, 256, (2, 3, 4, 3), dtype=np.uint8)
    (tmp_path / "f.raw").write_bytes(frames.tobytes())
    r = run_tool(tool, "-d", sim_arg(), "--raw", "4x3", str(tmp_path / "f.raw"))
    assert r.returncode == 0, r.stderr
    got = parse_csv(r.stdout)
    for k in range(2):
        cols, rows = fake_expected(frames[k], k + 1)  # the device's frame counter counts on
        assert [int(got[k]["col"][i]["pos_fixed"]) for i in range(4)] == cols
        assert [int(got[k]["row"][i]["pos_fixed"]) for i in range(3)] == rows


@pytest.mark.parametrize(
    ("setup", "args", "code", "message"),
    [
        (None, ["missing.ppm"], 2, "missing.ppm: No such file"),
        ("P6\n3 2\n65535\n", ["x.ppm"], 2, "maxval 65535 not supported"),
        ("P6\n3 2\n255\nabc", ["x.ppm"], 2, "truncated image data"),
        ("P3\n3 2\n255\n", ["x.ppm"], 2, "not a binary PPM"),
        ("P6\n641 1\n255\n", ["x.ppm"], 2, "does not fit"),
        ("P6\n3 x\n255\n", ["x.ppm"], 2, "malformed PNM header"),
        ("abcdefg", ["--raw", "2x1", "x.ppm"], 2, "truncated raw frame"),
        (None, ["--raw", "2y1", "x.ppm"], 2, "--raw wants WxH"),
        (None, ["--raw", "4097x1", "x.ppm"], 2, "--raw wants WxH"),  # past the largest frame of any build
        ("x" * 1923, ["--raw", "641x1", "x.ppm"], 2, "does not fit"),  # past this device's 640x480
        (None, ["--threshold", "256", "x.ppm"], 2, "--threshold must be an integer in 0..255"),
        (None, ["--threshold", "-1", "x.ppm"], 2, "--threshold must be"),
        (None, ["--taps", "8", "x.ppm"], 2, "--taps must be odd"),
        (None, ["--sigma", "0", "x.ppm"], 2, "--sigma must be a number > 0"),
        (None, ["--weights", "1,2", "x.ppm"], 2, "--weights wants R,G,B"),
        (None, ["--weights", "1,2,257", "x.ppm"], 2, "--weights wants R,G,B"),
        (None, ["--bogus", "1", "x.ppm"], 2, "unknown option --bogus"),
        (None, ["--timeout-ms"], 2, "needs a value"),
        (None, [], 2, "no input images"),
    ],
)
def test_capture_bad_input(tool: Path, tmp_path: Path, setup: str | None, args: list, code: int,
                           message: str) -> None:
    if setup is not None:
        (tmp_path / "x.ppm").write_bytes(setup.encode())
    args = [str(tmp_path / a) if a.endswith(".ppm") else a for a in args]
    r = run_tool(tool, "-d", sim_arg(), *args)
    assert r.returncode == code, (r.returncode, r.stderr)
    assert message in r.stderr
    assert "Traceback" not in r.stderr and "runtime error" not in r.stderr


def test_capture_device_errors(tool: Path, tmp_path: Path) -> None:
    write_ppm(tmp_path / "a.ppm", np.zeros((2, 2, 3), dtype=np.uint8))
    r = run_tool(tool, "-d", "sim:/nonexistent/libplazer_sim.so", str(tmp_path / "a.ppm"))
    assert r.returncode == 3 and "nonexistent" in r.stderr
    r = run_tool(tool, "-d", str(tmp_path / "no-such-device"), str(tmp_path / "a.ppm"))
    assert r.returncode == 3 and "No such file" in r.stderr
    r = run_tool(tool, "-d", "mem:0x123", str(tmp_path / "a.ppm"))
    assert r.returncode == 3 and "page-aligned" in r.stderr
    r = run_tool(tool, "-d", sim_arg(), str(tmp_path / "a.ppm"), env={"PLAZER_FAKE_BAD_ID": "1"})
    assert r.returncode == 3 and "ID register mismatch" in r.stderr
    r = run_tool(tool, "-d", sim_arg(), "--timeout-ms", "3", str(tmp_path / "a.ppm"),
                 env={"PLAZER_FAKE_NEVER_DONE": "1"})
    assert r.returncode == 1 and "timed out" in r.stderr
    assert "runtime error" not in r.stderr


# ---- the model's compiled inner loops (plazer/_kernels.c) ----------------------------------------------------
KERNELS = FW.parent / "plazer" / "_kernels.c"


def test_model_kernels_cppcheck() -> None:
    need("cppcheck")
    import sysconfig

    r = subprocess.run(["cppcheck", "--error-exitcode=1", "--enable=warning,style,performance,portability",
                        "--std=c99", "--inline-suppr", "--suppress=missingIncludeSystem",
                        f"-I{sysconfig.get_paths()['include']}", str(KERNELS)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]


def test_model_kernels_under_asan_ubsan(tmp_path: Path) -> None:
    """The extension built with AddressSanitizer and UBSan, loaded in place of the installed one, under the
    kernels' own tests and the model's (the fast path against the plain spec)."""
    need("gcc")
    import sysconfig

    so = tmp_path / "_kernels.so"
    san = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
    subprocess.run(["gcc", "-O1", "-g", "-std=c99", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", *san,
                    f"-I{sysconfig.get_paths()['include']}", str(KERNELS), "-o", str(so)], check=True)
    libasan = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True).stdout.strip()
    script = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('plazer._kernels', {str(so)!r})\n"
        "mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)\n"
        "sys.modules['plazer._kernels'] = mod\n"
        "from plazer import model\n"
        "assert model._kernels is mod\n"
        "import pytest\n"
        "sys.exit(pytest.main(['-q', '-x', '-p', 'no:cacheprovider', sys.argv[1], sys.argv[2]]))\n"
    )
    tests = [str(FW.parent / "tests" / name) for name in ("test_kernels.py", "test_model.py")]
    env = {**os.environ, "LD_PRELOAD": libasan, "ASAN_OPTIONS": "detect_leaks=0", "PYTHONMALLOC": "malloc"}
    r = subprocess.run([sys.executable, "-c", script, *tests], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr
