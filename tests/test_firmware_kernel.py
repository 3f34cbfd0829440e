"""Slow firmware checks (``nox -s firmware``): the core's unit tests cross-built for armhf under
qemu-arm-static, the C kernel-from-sigma under armhf, plazer.ko for amd64 and armmp with W=1 and sparse
(C=2), checkpatch, cppcheck, clang-tidy, and the emulated ARM Linux test (Debian armmp kernel under
qemu-system-arm, insmod, ioctls, read()/poll(), rmmod).  They need the toolchain of firmware/scripts/setup-toolchain.sh.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from test_firmware import BUILD, FW, cases_and_expected, need, run_sigma_table

pytestmark = pytest.mark.slow
STAMP = Path("/opt/plazer-toolchain/.complete-v5")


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
    for check in ("no per-open leak", "rmmod unbind", "handler claimed its interrupt (IRQ_HANDLED)",
                  "handler declined a foreign interrupt (IRQ_NONE)", "plazer-capture CSV carries the results areas",
                  "poll() reports POLLIN | POLLRDNORM once the frame finished",
                  "read() returns the frame RESULTS returns", "read() into a buffer one position short",
                  "O_NONBLOCK read() with no frame waiting", "a reader blocked in read() is woken by the unbind",
                  "kernel log clean"):
        assert f"ok {check}" in log, check


def _board_dtb(tmp_path: Path, board: str) -> tuple[str, Path]:
    env = dict(line.split("=", 1) for line in STAMP.read_text().split())
    pre = subprocess.run(["cpp", "-nostdinc", "-undef", "-x", "assembler-with-cpp", "-D__DTS__",
                          f"-I{env['KERNEL_DTS']}", f"-I{FW / 'dt'}", f"-I{env['KERNEL_DT_INCLUDE']}", board],
                         capture_output=True, text=True, check=True).stdout
    out = tmp_path / (Path(board).stem + ".dtb")
    r = subprocess.run(["dtc", "-I", "dts", "-O", "dtb", "-o", str(out), "-"], input=pre, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    return r.stderr, out


def _fdtget(*args: str) -> list[str]:
    return subprocess.run(["fdtget", *args], capture_output=True, text=True, check=True).stdout.split()


@pytest.mark.parametrize("board", ["de1soc", "de0_nano_soc"])
def test_cyclone5_dt_fragment_compiles(tmp_path: Path, board: str) -> None:
    """The DE1-SoC DT (ours: Linux 6.1 has none) and, as a cross-check, Debian's DE0-Nano-SoC DT with the
    PLazeR fragment compile without a dtc warning (the DE0-Nano-SoC: none beyond its own) and yield the node
    the driver binds to, at the lightweight bridge's 0xFF200000, IRQ on GIC SPI 40."""
    need("dtc", "cpp", "fdtget")
    env = dict(line.split("=", 1) for line in STAMP.read_text().split())
    if board == "de1soc":
        warnings, dtb = _board_dtb(tmp_path, str(FW / "dt" / "socfpga_cyclone5_de1soc-plazer.dts"))
        # Debian's socfpga.dtsi has warnings of its own; none may come from our files or nodes
        ours = [w for w in warnings.splitlines() if not w.startswith(env["KERNEL_DTS"] + "/socfpga.dtsi:")]
        assert not ours, ours
    else:
        upstream = f"{env['KERNEL_DTS']}/socfpga_cyclone5_de0_nano_soc.dts"
        base, _ = _board_dtb(tmp_path, upstream)
        src = tmp_path / "de0.dts"
        src.write_text(f'#include "{upstream}"\n#include "socfpga_cyclone5-plazer.dtsi"\n')
        warnings, dtb = _board_dtb(tmp_path, str(src))
        assert warnings == base, warnings
    node = "/soc/bridge@ff200000/plazer@0"
    assert _fdtget(str(dtb), node, "compatible") == ["plazer,laser-line-1.0"]
    assert _fdtget(str(dtb), "-tx", "/soc/bridge@ff200000", "ranges") == ["0", "ff200000", "200000"]
    # room for the largest build's address space (4096x4096, four windows); the driver refuses a smaller one
    assert _fdtget(str(dtb), "-tx", node, "reg") == ["0", "20000"]
    assert _fdtget(str(dtb), "-tx", node, "interrupts") == ["0", "28", "4"]  # GIC SPI 40, level high


def test_dt_binding_is_valid_dt_schema_and_checks_nodes(tmp_path: Path) -> None:
    """The binding passes dt-schema's meta-schema, its example validates against it, and the validator is
    not a rubber stamp: an example with an undocumented property is reported."""
    need("dtc", "cpp")
    env = dict(line.split("=", 1) for line in STAMP.read_text().split())
    bindir = Path(env["DTSCHEMA"])
    binding = FW / "dt" / "bindings" / "misc" / "plazer,laser-line.yaml"
    r = subprocess.run([str(bindir / "dt-doc-validate"), str(binding)], capture_output=True, text=True)
    assert r.returncode == 0 and not (r.stdout + r.stderr).strip(), r.stdout + r.stderr
    schema = tmp_path / "schema.json"
    subprocess.run([str(bindir / "dt-mk-schema"), "-j", str(FW / "dt" / "bindings"), "-o", str(schema)],
                   check=True, capture_output=True)
    example = subprocess.run([str(bindir / "dt-extract-example"), str(binding)], capture_output=True, text=True,
                             check=True).stdout

    def validate(dts: str) -> str:
        pre = subprocess.run(["cpp", "-nostdinc", "-undef", "-x", "assembler-with-cpp",
                              f"-I{env['KERNEL_DT_INCLUDE']}"], input=dts, capture_output=True, text=True,
                             check=True).stdout
        dtb = tmp_path / "ex.dtb"
        subprocess.run(["dtc", "-q", "-I", "dts", "-O", "dtb", "-o", str(dtb), "-"], input=pre, check=True,
                       capture_output=True, text=True)
        v = subprocess.run([str(bindir / "dt-validate"), "-s", str(schema), str(dtb)], capture_output=True,
                           text=True)
        return (v.stdout + v.stderr).strip()

    assert validate(example) == ""
    bad = example.replace('compatible = "plazer,laser-line-1.0";', 'compatible = "plazer,laser-line-1.0"; bogus = <1>;')
    assert "'bogus' does not match" in validate(bad)
    assert "'reg' is a required property" in validate(example.replace("reg = <0xff200000 0x4000>;", ""))
