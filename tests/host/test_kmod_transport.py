"""kmod:/dev/plazer: the ioctl ABI generated from the uapi header, and the transport against a fake module.

The emulated ARM Linux that loads the real module (tests/test_firmware_kernel.py) has no Python, so the
Python side runs here against :class:`plazer.sim.kmod.FakePlazerModule`, which answers the ioctls as
plazer_drv.c does with the host driver on a simulated SoC behind it.  What keeps the two sides honest is the
ABI itself: the structures and numbers are generated from the header, and a C program compiled against the
header prints the sizes, offsets and numbers that the ctypes structures must have.
"""

from __future__ import annotations

import ctypes
import errno
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from plazer.sim.amaranth_soc import AmaranthTransport
from plazer.sim.kmod import FakePlazerModule

from plazer import devices, model, spec
from plazer.device import DeviceError
from plazer.regmap import ID_MAGIC, REGMAP
from plazer.spec import Window, WindowAxis
from plazer.transports import kmod_abi as abi
from plazer.transports import uapi
from plazer.transports.kmod import KmodTransport

W, H, TAPS = 12, 8, 3



def test_generated_abi_is_current() -> None:
    assert uapi.main(["--check"]) == 0


@pytest.mark.skipif(not shutil.which("gcc"), reason="needs gcc and the Linux uapi headers")
def test_abi_matches_the_c_compiler(tmp_path: Path) -> None:
    lines = ['#include <stdio.h>', '#include <stddef.h>', '#include "plazer.h"', "int main(void) {"]
    expect = []
    for name, struct in abi.STRUCTS.items():
        lines.append(f'printf("%zu\\n", sizeof(struct {name}));')
        expect.append(ctypes.sizeof(struct))
        for fname, _ in struct._fields_:
            lines.append(f'printf("%zu\\n", offsetof(struct {name}, {fname}));')
            expect.append(getattr(struct, fname).offset)
    for name, number in abi.IOCTLS.items():
        lines.append(f'printf("%lu\\n", (unsigned long){name});')
        expect.append(number)
    lines += ["return 0;", "}"]
    src = tmp_path / "abi.c"
    src.write_text("\n".join(lines))
    exe = tmp_path / "abi"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", f"-I{uapi.HEADER.parent}", str(src), "-o", str(exe)],
                   check=True)
    got = [int(x) for x in subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()]
    assert got == expect


@pytest.fixture(scope="module")
def module() -> FakePlazerModule:
    return FakePlazerModule(AmaranthTransport(taps=TAPS, max_width=W, max_height=H, fifo_depth=16))


def kmod(module: FakePlazerModule, path: str = "/dev/plazer") -> KmodTransport:
    return KmodTransport(path, ioctl=module.ioctl, opener=module.open, closer=module.close)


def frame(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    f = rng.integers(0, 50, size=(H, W, 3), dtype=np.uint8)
    f[3, :, 0] = 240
    f[:, 5, 0] = 220
    return f


def test_frame_through_the_ioctls_is_bit_exact(module: FakePlazerModule) -> None:
    with kmod(module) as t:
        cfg = model.Config.from_sigma(0.8, 3, threshold=40, min_weight=1)
        r = t.run(frame(1), cfg)
        assert r.stats["bit_exact"] and r.positions == model.process(frame(1), cfg)
        assert r.stats["frame_count"] >= 1 and r.stats["cycles"] >= W * H
    assert module.calls[-3:] == ["PLAZER_IOC_CONFIGURE", "PLAZER_IOC_PROCESS", "PLAZER_IOC_STATUS"]


def test_windows_through_the_ioctls_are_the_models(module: FakePlazerModule) -> None:
    """ABI 2: the windows travel in the configuration, every window's columns then rows come back in one
    array, and the transport splits them as model.process_windows gives them."""
    with kmod(module) as t:
        cfg = model.Config.from_sigma(0.8, 3, threshold=40, min_weight=1)
        wins = [Window(2, 0, W, 5, WindowAxis.COLS), Window(0, 1, 9, H, WindowAxis.BOTH)]
        r = t.run(frame(2), cfg, windows=wins)
        want = model.process_windows(frame(2), cfg, wins, geometry=spec.Geometry(W, H))
        assert r.stats["bit_exact"] and r.windows == want and len(r.windows[0].columns) == W - 2
        assert r.positions == want[0]


def test_a_caller_of_abi_1_gets_eproto(module: FakePlazerModule) -> None:
    """Every frame, results and status ioctl of ABI 1 is refused with EPROTO, and a structure that says
    another ABI too: a caller built against the old header never reads positions of another format."""
    fd = module.open("/dev/plazer", 0)
    try:
        for number in (abi.PLAZER_IOC_ABI1_CONFIGURE, abi.PLAZER_IOC_ABI1_PROCESS, abi.PLAZER_IOC_ABI1_STATUS,
                       abi.PLAZER_IOC_ABI1_RESULTS):
            with pytest.raises(OSError) as e:
                module.ioctl(fd, number, bytearray(68))
            assert e.value.errno == errno.EPROTO
        c = abi.plazer_ioc_config()
        c.abi = 1
        with pytest.raises(OSError) as e:
            module.ioctl(fd, abi.PLAZER_IOC_CONFIGURE, c)
        assert e.value.errno == errno.EPROTO
        v = ctypes.c_uint32(0)
        module.ioctl(fd, abi.PLAZER_IOC_VERSION, v)
        assert v.value == abi.PLAZER_IOC_ABI_VERSION == 2
    finally:
        module.close(fd)


def test_a_module_of_abi_1_is_refused_at_open(module: FakePlazerModule) -> None:
    def old_module(fd: int, request: int, arg: object) -> int:
        if request == abi.PLAZER_IOC_VERSION:
            raise OSError(errno.ENOTTY, "Inappropriate ioctl for device")
        return module.ioctl(fd, request, arg)

    with pytest.raises(DeviceError, match="ioctl ABI 1"):
        KmodTransport("/dev/plazer", ioctl=old_module, opener=module.open, closer=module.close)


def test_registers_the_abi_shows(module: FakePlazerModule) -> None:
    with kmod(module) as t:
        assert t.read32(REGMAP.id.offset) == ID_MAGIC
        caps = t.read32(REGMAP.caps.offset)
        assert REGMAP.caps.max_width.extract(caps) == W and REGMAP.caps.max_height.extract(caps) == H
        pipe = t.read32(REGMAP.pipe_caps.offset)
        assert REGMAP.pipe_caps.taps.extract(pipe) == TAPS and REGMAP.pipe_caps.windows.extract(pipe) == 2
        assert t.can_read(REGMAP.status.offset) and not t.can_read(REGMAP.threshold.offset)
        with pytest.raises(DeviceError, match="THRESHOLD is not reachable through /dev/plazer"):
            t.read32(REGMAP.threshold.offset)
        with pytest.raises(DeviceError, match="writing THRESHOLD is not possible"):
            t.write32(REGMAP.threshold.offset, 1)
        t.write32(REGMAP.errors.offset, 0xFFFFFFFF)  # PLAZER_IOC_CLEAR_ERRORS
        assert module.calls[-1] == "PLAZER_IOC_CLEAR_ERRORS"
        with pytest.raises(DeviceError, match="bus error at 0x00004028"):
            t.read32(0x4028)


def test_errno_becomes_a_device_error(module: FakePlazerModule) -> None:
    with kmod(module) as t:
        with pytest.raises(DeviceError, match=r"PLAZER_IOC_PROCESS failed with EINVAL"):
            fr = abi.plazer_ioc_frame()  # not configured on this file
            fr.abi = abi.PLAZER_IOC_ABI_VERSION
            t._call("PLAZER_IOC_PROCESS", fr)
        too_big = np.zeros((H, W + 1, 3), dtype=np.uint8)
        with pytest.raises(DeviceError, match="ERANGE"):
            t.run(too_big, model.Config.from_sigma(0.8, 3))
    with pytest.raises(DeviceError, match="cannot open /dev/nothing"):
        kmod(module, "/dev/nothing")


def test_results_after_a_failed_frame_are_refused(module: FakePlazerModule, monkeypatch: pytest.MonkeyPatch) -> None:
    """As the module: a failed frame leaves the results areas part overwritten, so RESULTS has none."""
    def stuck(*args: object, **kwargs: object) -> None:
        raise DeviceError("the frame did not finish within 1 s")

    cfg = model.Config.from_sigma(0.8, 3, threshold=40, min_weight=1)
    rs = abi.plazer_ioc_results()
    rs.abi = abi.PLAZER_IOC_ABI_VERSION
    with kmod(module) as t:
        t.run(frame(3), cfg)
        fd = module.open("/dev/plazer", 0)
        try:
            assert module.ioctl(fd, abi.PLAZER_IOC_RESULTS, rs) == 0 and rs.width == W
            monkeypatch.setattr(module.dev, "process_windows", stuck)
            with pytest.raises(DeviceError, match="ETIMEDOUT"):
                t.run(frame(3), cfg)
            with pytest.raises(OSError) as e:
                module.ioctl(fd, abi.PLAZER_IOC_RESULTS, rs)
            assert e.value.errno == errno.EINVAL
        finally:
            module.close(fd)


def test_registry_resolves_kmod() -> None:
    ref = devices.get("kmod")
    assert ref.arg == "/dev/plazer" and ref.has_registers
    assert devices.get("kmod:/dev/plazer1").arg == "/dev/plazer1"
