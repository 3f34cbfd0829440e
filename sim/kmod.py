"""A stand-in for the kernel module: the ``/dev/plazer`` ioctl ABI served in Python over any transport.

:class:`FakePlazerModule` gives :class:`plazer.transports.kmod.KmodTransport` the ``open``/``ioctl``/``close``
it would get from the kernel, and answers each ioctl as ``firmware/linux/plazer_drv.c`` does: the same checks
and errno values (reserved fields, lengths, configuration, timeouts), a configuration per open file, pixels
read from and positions written to the caller's buffers through the pointers in the structures.  Behind it
the ordinary host driver (:class:`plazer.device.Device`) runs the frame on a simulated SoC, so a test drives
the kmod transport end to end where the emulated ARM Linux (which has no Python) cannot.
"""

from __future__ import annotations

import ctypes
import errno

import numpy as np

from plazer import spec
from plazer.device import Device, DeviceError, Transport
from plazer.errors import PlazerError
from plazer.model import Config
from plazer.transports import kmod_abi as abi

__all__ = ["FakePlazerModule"]

MAX_TIMEOUT_MS = 60000
DEFAULT_TIMEOUT_MS = 1000
#: ABI 1's frame, results and status numbers: refused with EPROTO, as the module does
ABI1 = frozenset((abi.PLAZER_IOC_ABI1_CONFIGURE, abi.PLAZER_IOC_ABI1_PROCESS, abi.PLAZER_IOC_ABI1_STATUS,
                  abi.PLAZER_IOC_ABI1_RESULTS))


def _fail(code: int) -> OSError:
    return OSError(code, f"ioctl: {errno.errorcode[code]}")


def _zero(arr: object) -> bool:
    return not any(arr)


class FakePlazerModule:
    """The module's misc device over ``transport``; ``open``, ``ioctl`` and ``close`` are what
    :class:`~plazer.transports.kmod.KmodTransport` takes as ``opener``, ``ioctl`` and ``closer``."""

    def __init__(self, transport: Transport, path: str = "/dev/plazer") -> None:
        self.path = path
        self.dev = Device.open(transport)
        self.files: dict[int, dict] = {}
        self._next_fd = 100
        self.last: tuple | None = None  # (config, width, height, windows) of the last finished frame
        self.calls: list[str] = []

    def open(self, path: str, flags: int) -> int:
        if path != self.path:
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", path)
        fd = self._next_fd
        self._next_fd += 1
        self.files[fd] = {"config": None}
        return fd

    def close(self, fd: int) -> None:
        self.files.pop(fd)

    def ioctl(self, fd: int, request: int, arg: object) -> int:
        if fd not in self.files:
            raise _fail(errno.EBADF)
        if request in ABI1:
            raise _fail(errno.EPROTO)
        name = next((n for n, v in abi.IOCTLS.items() if v == request), None)
        if name is None:
            raise _fail(errno.ENOTTY)
        self.calls.append(name)
        return getattr(self, "_" + name.removeprefix("PLAZER_IOC_").lower())(self.files[fd], arg)

    # ---- the handlers (plazer_drv.c) ----------------------------------------------------------------------------
    def _version(self, f: dict, v: ctypes.c_uint32) -> int:
        v.value = abi.PLAZER_IOC_ABI_VERSION
        return 0

    def _configure(self, f: dict, uc: abi.plazer_ioc_config) -> int:
        if uc.abi != abi.PLAZER_IOC_ABI_VERSION:
            raise _fail(errno.EPROTO)
        if not _zero(uc.pad0) or not _zero(uc.reserved) or uc.taps > abi.PLAZER_IOC_MAX_TAPS:
            raise _fail(errno.EINVAL)
        if not 1 <= uc.windows <= abi.PLAZER_IOC_MAX_WINDOWS:
            raise _fail(errno.EINVAL)
        if any(uc.coef[i] for i in range(uc.taps, abi.PLAZER_IOC_MAX_TAPS)):
            raise _fail(errno.EINVAL)
        unused = range(uc.windows, abi.PLAZER_IOC_MAX_WINDOWS)
        if any(a[i] for a in (uc.win_x0, uc.win_y0, uc.win_x1, uc.win_y1, uc.win_axis) for i in unused):
            raise _fail(errno.EINVAL)
        try:
            cfg = Config(threshold=uc.threshold, min_weight=uc.min_weight,
                         channel_weights=tuple(uc.channel_weights), kernel=tuple(uc.coef[:uc.taps]),
                         shift=uc.shift, weight_mode=uc.weight_mode, segment_mode=uc.segment_mode)
            windows = tuple(spec.Window(uc.win_x0[i], uc.win_y0[i], uc.win_x1[i], uc.win_y1[i], uc.win_axis[i])
                            for i in range(uc.windows))
        except PlazerError:
            raise _fail(errno.EINVAL) from None
        on = [w for w in windows if w.on]
        if uc.width < 1 or uc.height < 1 or not on:
            raise _fail(errno.EINVAL)
        if any(not (0 <= w.x0 < w.x1 <= uc.width and 0 <= w.y0 < w.y1 <= uc.height) for w in on):
            raise _fail(errno.EINVAL)
        info = self.dev.info
        if (uc.width > info.max_width or uc.height > info.max_height or uc.taps > info.taps
                or uc.windows > info.windows):
            raise _fail(errno.ERANGE)
        f["config"] = (cfg, uc.width, uc.height, windows)
        return 0

    @staticmethod
    def _count(windows: tuple) -> int:
        return sum((w.x1 - w.x0 if w.has_cols else 0) + (w.y1 - w.y0 if w.has_rows else 0)
                   for w in windows if w.on)

    def _process(self, f: dict, fr: abi.plazer_ioc_frame) -> int:
        if fr.abi != abi.PLAZER_IOC_ABI_VERSION:
            raise _fail(errno.EPROTO)
        if not _zero(fr.reserved) or f["config"] is None:
            raise _fail(errno.EINVAL)
        cfg, w, h, windows = f["config"]
        if fr.pixels_len != w * h * 3 or not fr.pixels:
            raise _fail(errno.EINVAL)
        fr.positions_written = self._count(windows)
        fr.pos_frac_bits = self.dev.info.pos_frac_bits
        if fr.positions and fr.positions_len < fr.positions_written:
            raise _fail(errno.ENOSPC)
        if fr.timeout_ms > MAX_TIMEOUT_MS:
            raise _fail(errno.EINVAL)
        frame = np.frombuffer(ctypes.string_at(fr.pixels, fr.pixels_len), dtype=np.uint8).reshape(h, w, 3)
        self.dev.timeout_s = (fr.timeout_ms or DEFAULT_TIMEOUT_MS) / 1000
        try:
            self.dev.configure(cfg)
            got = self.dev.process_windows(frame, windows)
        except DeviceError as e:
            self.dev.abort()
            self.last = None  # the results areas hold part of the failed frame
            raise _fail(errno.ETIMEDOUT if "within" in str(e) or "stayed" in str(e) else errno.EIO) from e
        self.last = f["config"]
        self._copy_out(fr.positions, got)
        st = self.dev.status()
        fr.frame_count, fr.cycles = st.frame_count, st.cycles
        return 0

    @staticmethod
    def _copy_out(ptr: int, got: tuple) -> None:
        """Every window's columns then rows, in window order, at ``ptr`` (the ABI's positions array)."""
        if ptr:
            data = np.concatenate([np.concatenate([p.columns, p.rows]) for p in got]).astype(np.uint16)
            ctypes.memmove(ptr, data.ctypes.data, data.nbytes)

    def _results(self, f: dict, rs: abi.plazer_ioc_results) -> int:
        if rs.abi != abi.PLAZER_IOC_ABI_VERSION:
            raise _fail(errno.EPROTO)
        if not _zero(rs.reserved) or self.last is None:
            raise _fail(errno.EINVAL)
        cfg, w, h, windows = self.last
        n = self._count(windows)
        if rs.positions and rs.positions_len < n:
            raise _fail(errno.ENOSPC)
        self._copy_out(rs.positions, self.dev.results())
        rs.positions_written, rs.pos_frac_bits = n, self.dev.info.pos_frac_bits
        rs.width, rs.height = w, h
        for i in range(abi.PLAZER_IOC_MAX_WINDOWS):
            win = windows[i] if i < len(windows) else spec.Window(0, 0, 0, 0, spec.WindowAxis.OFF)
            rs.win_x0[i], rs.win_y0[i], rs.win_x1[i], rs.win_y1[i] = win.x0, win.y0, win.x1, win.y1
            rs.win_axis[i] = int(win.axis)
        return 0

    def _status(self, f: dict, us: abi.plazer_ioc_status) -> int:
        info, regs = self.dev.info, self.dev.regs
        us.abi = abi.PLAZER_IOC_ABI_VERSION
        us.id, us.version = regs.id.read_raw(), regs.version.read_raw()
        us.max_width, us.max_height, us.taps = info.max_width, info.max_height, info.taps
        us.windows, us.pos_frac_bits = info.windows, info.pos_frac_bits
        us.fifo_depth = info.fifo_depth
        us.status, us.errors = regs.status.read_raw(), regs.errors.read_raw()
        us.frame_count, us.cycles = regs.frame_count.read_raw(), regs.cycles.read_raw()
        us.stall_cycles, us.fifo_level = regs.stall_cycles.read_raw(), regs.fifo_level.read_raw()
        # frame_version stays 0: this stand-in serves the ioctls only, not read()/poll()
        return 0

    def _clear_errors(self, f: dict, mask: ctypes.c_uint32) -> int:
        self.dev.regs.errors.write_raw(mask.value)
        return 0

    def _reset(self, f: dict, arg: object) -> int:
        self.dev.soft_reset()
        self.last = None
        return 0
