"""Slow firmware checks (``nox -s firmware``): the core's unit tests cross-built for armhf under
qemu-arm-static, the C kernel-from-sigma under armhf, plazer.ko for amd64 and armmp with W=1 and sparse
(C=2), checkpatch, cppcheck, clang-tidy, and the emulated ARM Linux test (Debian armmp kernel under
qemu-system-arm, insmod, ioctls, rmmod).  They need the toolchain of firmware/scripts/setup-toolchain.sh.
"""

from __future__ import annotations

import re
import subprocess

import pytest
from test_firmware import BUILD, FW, cases_and_expected, need, run_sigma_table

pytestmark = pytest.mark.slow


def make_out(*targets: str, timeout: float = 900) -> str:
    r = subprocess.run(["make", "--no-print-directory", "-C", str(FW), *targets], capture_output=True, text=True,
                       timeout=timeout)
    out = r.stdout + r.stderr
    assert r.returncode == 0, f"make {' '.join(targets)} failed:\n{out[-6000:]}"
    return out


def test_core_unit_tests_armhf_qemu_user() -> None:
    need("arm-linux-gnueabihf-gcc", "qemu-arm-static")
    out = make_out("test-armhf")
    m = re.search(r"^(\d+) passed, (\d+) failed$", out, re.M)
    assert m and int(m.group(2)) == 0 and int(m.group(1)) > 900, out[-3000:]


def test_kernel_from_sigma_matches_python_armhf() -> None:
    need("arm-linux-gnueabihf-gcc", "qemu-arm-static")
    make_out("sigma-armhf")
    cases, want = cases_and_expected()
    got = run_sigma_table(["qemu-arm-static", str(BUILD / "sigma_table.armhf")], cases)
    bad = [(c, g, w) for c, g, w in zip(cases, got, want, strict=True) if g != w]
    assert not bad, bad[:5]


@pytest.mark.parametrize("arch", ["amd64", "armmp"])
def test_module_builds_warning_free_and_sparse_clean(arch: str) -> None:
    need("make", "sparse", "arm-linux-gnueabihf-gcc")
    out = make_out(f"module-{arch}")
    assert (BUILD / f"mod-{arch}" / "linux" / "plazer.ko").exists()
    # sparse really ran on both files (C=2 checks every source), and nobody complained
    assert len(re.findall(r"^\s+CHECK\s+\S+plazer_(drv|core)\.c$", out, re.M)) == 2, out
    complaints = [ln for ln in out.splitlines() if re.search(r"warning|error|sparse:", ln, re.I)
                  and "Skipping BTF generation" not in ln]
    assert not complaints, "\n".join(complaints)


def test_checkpatch_strict_clean() -> None:
    need("perl")
    out = make_out("checkpatch")
    totals = re.findall(r"^total: (\d+) errors, (\d+) warnings, (\d+) checks", out, re.M)
    assert len(totals) == 5 and all(t == ("0", "0", "0") for t in totals), out


def test_cppcheck_clean() -> None:
    need("cppcheck")
    make_out("cppcheck")


def test_clang_tidy_clean() -> None:
    need("clang-tidy")
    make_out("clang-tidy")


def test_emulated_arm_linux_insmod_ioctls_rmmod() -> None:
    need("qemu-system-arm", "dtc", "cpio", "arm-linux-gnueabihf-gcc")
    r = subprocess.run(["make", "--no-print-directory", "-C", str(FW), "qemu-test"], capture_output=True,
                       text=True, timeout=900)
    log = r.stdout + r.stderr
    verdict = [ln for ln in log.splitlines() if ln.startswith("PLAZER-QEMU-TEST: ")]
    fails = [ln for ln in log.splitlines() if ln.startswith("FAIL")]
    assert verdict and verdict[-1].startswith("PLAZER-QEMU-TEST: PASS"), "\n".join(fails) + log[-4000:]
    assert r.returncode == 0 and not fails
    # every in-VM phase ran and passed, not just the summary line
    for phase in ("timeout", "data", "unbind"):
        assert re.search(rf"^plazer_test {phase}: \d+ passed, 0 failed$", log, re.M), phase
    assert "no per-open leak" in log and "rmmod unbind" in log
