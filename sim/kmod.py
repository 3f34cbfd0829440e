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

from plazer.device import Device, DeviceError, Transport
from plazer.errors import PlazerError
from plazer.model import Config
from plazer.transports import kmod_abi as abi

__all__ = ["FakePlazerModule"]

MAX_TIMEOUT_MS = 60000
DEFAULT_TIMEOUT_MS = 1000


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
        self.last: tuple[int, int] = (0, 0)  # size of the last finished frame (0 before the first)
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
        name = next((n for n, v in abi.IOCTLS.items() if v == request), None)
        if name is None:
            raise _fail(errno.ENOTTY)
        self.calls.append(name)
        return getattr(self, "_" + name.removeprefix("PLAZER_IOC_").lower())(self.files[fd], arg)

    # ---- the handlers (plazer_drv.c) ----------------------------------------------------------------------------
    def _configure(self, f: dict, uc: abi.plazer_ioc_config) -> int:
        if not _zero(uc.pad0) or not _zero(uc.reserved) or uc.taps > abi.PLAZER_IOC_MAX_TAPS:
            raise _fail(errno.EINVAL)
        if any(uc.coef[i] for i in range(uc.taps, abi.PLAZER_IOC_MAX_TAPS)):
            raise _fail(errno.EINVAL)
        info = self.dev.info
        if not (1 <= uc.width <= info.max_width and 1 <= uc.height <= info.max_height) or uc.taps > info.taps:
            raise _fail(errno.ERANGE)
        try:
            cfg = Config(threshold=uc.threshold, min_weight=uc.min_weight,
                         channel_weights=tuple(uc.channel_weights), kernel=tuple(uc.coef[:uc.taps]),
                         shift=uc.shift, weight_mode=uc.weight_mode, segment_mode=uc.segment_mode)
        except PlazerError:
            raise _fail(errno.EINVAL) from None
        f["config"] = (cfg, uc.width, uc.height)
        return 0

    def _process(self, f: dict, fr: abi.plazer_ioc_frame) -> int:
        if not _zero(fr.reserved) or f["config"] is None:
            raise _fail(errno.EINVAL)
        cfg, w, h = f["config"]
        if fr.pixels_len != w * h * 3 or not fr.pixels:
            raise _fail(errno.EINVAL)
        if (fr.columns and fr.columns_len < w) or (fr.rows and fr.rows_len < h) or fr.timeout_ms > MAX_TIMEOUT_MS:
            raise _fail(errno.EINVAL)
        frame = np.frombuffer(ctypes.string_at(fr.pixels, fr.pixels_len), dtype=np.uint8).reshape(h, w, 3)
        self.dev.timeout_s = (fr.timeout_ms or DEFAULT_TIMEOUT_MS) / 1000
        try:
            self.dev.configure(cfg)
            pos = self.dev.process(frame)
        except DeviceError as e:
            self.dev.abort()
            raise _fail(errno.ETIMEDOUT if "within" in str(e) or "stayed" in str(e) else errno.EIO) from e
        self.last = (w, h)
        self._copy_out(fr.columns, pos.columns)
        self._copy_out(fr.rows, pos.rows)
        st = self.dev.status()
        fr.frame_count, fr.cycles = st.frame_count, st.cycles
        return 0

    @staticmethod
    def _copy_out(ptr: int, values: np.ndarray) -> None:
        if ptr:
            data = np.ascontiguousarray(values, dtype=np.uint16)
            ctypes.memmove(ptr, data.ctypes.data, data.nbytes)

    def _results(self, f: dict, rs: abi.plazer_ioc_results) -> int:
        w, h = self.last
        if not _zero(rs.reserved) or not w:
            raise _fail(errno.EINVAL)
        if (rs.columns and rs.columns_len < w) or (rs.rows and rs.rows_len < h):
            raise _fail(errno.EINVAL)
        self.dev._shape = (w, h)
        pos = self.dev.results()
        self._copy_out(rs.columns, pos.columns)
        self._copy_out(rs.rows, pos.rows)
        rs.width, rs.height = w, h
        return 0

    def _status(self, f: dict, us: abi.plazer_ioc_status) -> int:
        info, regs = self.dev.info, self.dev.regs
        us.id, us.version = regs.id.read_raw(), regs.version.read_raw()
        us.max_width, us.max_height, us.taps = info.max_width, info.max_height, info.taps
        us.fifo_depth = info.fifo_depth
        us.status, us.errors = regs.status.read_raw(), regs.errors.read_raw()
        us.frame_count, us.cycles = regs.frame_count.read_raw(), regs.cycles.read_raw()
        us.stall_cycles, us.fifo_level = regs.stall_cycles.read_raw(), regs.fifo_level.read_raw()
        return 0

    def _clear_errors(self, f: dict, mask: ctypes.c_uint32) -> int:
        self.dev.regs.errors.write_raw(mask.value)
        return 0

    def _reset(self, f: dict, arg: object) -> int:
        self.dev.soft_reset()
        self.last = (0, 0)
        return 0
