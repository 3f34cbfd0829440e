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
from plazer.sim.camera import SimulatedCamera
from plazer.sim.frames import moving_lines
from plazer.sim.kmod import FakePlazerModule
from plazer.sim.sccb import SCCBSlave

from plazer import devices, model, sensors, spec
from plazer.device import DeviceError
from plazer.pixelformat import PixelFormat, dvp_pixels, sensor_bytes
from plazer.regmap import ID_MAGIC, REGMAP
from plazer.sensors import SensorTiming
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


# ---- camera frames through the module ---------------------------------------------------------------------------
CAM_TIMING = SensorTiming(20, 12, h_blank=6, vsync_lines=1, back_lines=1, front_lines=1)
CAM_CONFIG = model.Config.from_sigma(0.8, taps=3, threshold=40, min_weight=1)


def camera_module() -> tuple[FakePlazerModule, SimulatedCamera]:
    cam = SimulatedCamera(SCCBSlave(sensors.OV7670), CAM_TIMING, pclk_ns=10)
    # a 0.8 MHz "clock" for the SCCB divider, so an access is a few hundred clocks (tests/soc/test_soc_camera.py)
    return FakePlazerModule(AmaranthTransport(taps=3, max_width=24, max_height=16, camera=cam, clk_hz=0.8e6)), cam


def camera_kmod(module: FakePlazerModule) -> KmodTransport:
    return KmodTransport("/dev/plazer", ioctl=module.ioctl, opener=module.open, closer=module.close,
                         reader=module.read, poller=module.poll)


def test_camera_frames_are_read_records_taken_on_the_interrupt() -> None:
    """The sensor reached over PLAZER_IOC_SCCB, the camera started through the ioctls, three sensor frames:
    each frame-done interrupt publishes one record, poll() says so, read() returns it bit-exact with the
    model; PROCESS is refused while the camera streams; after the stop, host frames run again."""
    module, cam = camera_module()
    with camera_kmod(module) as t:
        st = t.status()
        assert st.pipe_caps & REGMAP.pipe_caps.camera.mask and st.frame_version == abi.PLAZER_FRAME_VERSION
        assert REGMAP.pipe_caps.camera.extract(t.read32(REGMAP.pipe_caps.offset)) == 1
        bus = t.sccb()
        sensors.check_id(bus, sensors.OV7670)  # PID/VER read through the SoC's SCCB master
        bus.write(sensors.OV7670.device, 0x12, 0x04, wide=False)
        assert cam.slave.writes[-1] == (0x12, 0x04)

        fmt = PixelFormat.RGB565
        data = [sensor_bytes(moving_lines(k), fmt, False) for k in range(3)]
        cfg = t.start_camera(CAM_CONFIG, 20, 12, fmt)
        assert not t.readable()
        with pytest.raises(DeviceError, match="PLAZER_IOC_PROCESS failed with EBUSY"):
            t.run(moving_lines(9)[:8, :12], CAM_CONFIG)
        for d in data:
            cam.show(d)
        records = []
        while len(records) < 3:
            assert module.interrupt(timeout_s=0.5), "no frame-done interrupt"
            if t.readable():
                records.append(t.read_record())
                assert not t.readable()
        for rec, d in zip(records, data, strict=True):
            exp = model.process(dvp_pixels(d, fmt, False), cfg)
            got = rec.windows[0]
            assert np.array_equal(got.columns, exp.columns) and np.array_equal(got.rows, exp.rows)
            assert rec.camera and (rec.header.width, rec.header.height) == (20, 12)
            assert rec.header.positions_written == 20 + 12 and rec.header.errors == 0
        assert [r.sequence for r in records] == [1, 2, 3]
        assert [r.header.frame_count for r in records] == [1, 2, 3]
        cs = t.camera_status()
        assert (cs.streaming, cs.width, cs.height, cs.frames, cs.dropped, cs.records, cs.torn) == \
            (1, 20, 12, 3, 0, 3, 0)
        assert REGMAP.camera_ctrl.source.extract(cs.ctrl) == spec.FrameSource.CAMERA

        t.stop_camera()
        assert t.camera_status().streaming == 0
        r = t.run(moving_lines(7), CAM_CONFIG)
        assert r.stats["bit_exact"]
        host = t.read_record()
        assert not host.camera and host.sequence == 4


def test_the_camera_stops_with_the_file_that_started_it() -> None:
    """Closing another file leaves the stream alone; closing the one that started it stops the camera (the
    source back at HOST), so no stream outlives the program that asked for it."""
    module, _ = camera_module()
    watcher = camera_kmod(module)
    starter = camera_kmod(module)
    starter.start_camera(CAM_CONFIG, 20, 12, PixelFormat.RGB565)
    bystander = camera_kmod(module)
    bystander.close()
    assert watcher.camera_status().streaming == 1
    starter.close()
    cs = watcher.camera_status()
    assert cs.streaming == 0 and REGMAP.camera_ctrl.source.extract(cs.ctrl) == spec.FrameSource.HOST
    assert watcher.run(moving_lines(7), CAM_CONFIG).stats["bit_exact"]  # host frames run again
    watcher.close()


def test_a_camera_frame_torn_by_the_next_is_dropped_and_counted(monkeypatch: pytest.MonkeyPatch) -> None:
    """A frame committed while the driver copies the previous one out: that copy is a mix of two frames, so
    it is not published (torn); the newer frame comes with its own interrupt, one sequence number later."""
    module, cam = camera_module()
    fmt = PixelFormat.RGB565
    data = [sensor_bytes(moving_lines(k), fmt, False) for k in range(2)]
    copy = module.dev.results
    with camera_kmod(module) as t:
        cfg = t.start_camera(CAM_CONFIG, 20, 12, fmt)
        for d in data:
            cam.show(d)

        def slow_copy() -> tuple:
            got = copy()
            fc = module.dev.regs.frame_count.read_raw()
            while module.dev.regs.frame_count.read_raw() == fc:  # the next frame commits meanwhile
                module.dev.t.tick(200)
            return got

        monkeypatch.setattr(module.dev, "results", slow_copy)
        assert module.interrupt(timeout_s=0.5)
        assert not t.readable() and t.camera_status().torn == 1
        monkeypatch.setattr(module.dev, "results", copy)
        assert module.interrupt(timeout_s=0.5)
        rec = t.read_record()
        exp = model.process(dvp_pixels(data[1], fmt, False), cfg)
        assert np.array_equal(rec.windows[0].rows, exp.rows) and rec.sequence == 2
        assert t.camera_status().records == 1


def test_camera_ioctls_check_their_arguments_and_the_build() -> None:
    module, _ = camera_module()
    fd = module.open("/dev/plazer", 0)
    try:
        cam = abi.plazer_ioc_camera()
        cam.abi = abi.PLAZER_IOC_ABI_VERSION
        with pytest.raises(OSError) as e:  # not configured
            module.ioctl(fd, abi.PLAZER_IOC_CAMERA_START, cam)
        assert e.value.errno == errno.EINVAL
        cam.laser = spec.LaserMode.ALTERNATE  # no background store in this build
        with pytest.raises(OSError) as e:
            module.ioctl(fd, abi.PLAZER_IOC_CAMERA_START, cam)
        assert e.value.errno == errno.ERANGE
        sc = abi.plazer_ioc_sccb()
        sc.abi, sc.device, sc.reg, sc.op = abi.PLAZER_IOC_ABI_VERSION, 0x22, 0x0A, abi.PLAZER_SCCB_READ
        with pytest.raises(OSError) as e:  # nobody at that address
            module.ioctl(fd, abi.PLAZER_IOC_SCCB, sc)
        assert e.value.errno == errno.ENXIO
        sc.device, sc.reg = 0x21, 0x100
        with pytest.raises(OSError) as e:
            module.ioctl(fd, abi.PLAZER_IOC_SCCB, sc)
        assert e.value.errno == errno.EINVAL
    finally:
        module.close(fd)
    with kmod(FakePlazerModule(AmaranthTransport(taps=3, max_width=W, max_height=H))) as t:
        with pytest.raises(DeviceError, match="no camera input"):
            t.camera_status()
        with pytest.raises(DeviceError, match="no camera input"):
            t.sccb().read(0x21, 0x0A, wide=False)
