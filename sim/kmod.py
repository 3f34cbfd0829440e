"""A stand-in for the kernel module: the ``/dev/plazer`` ioctl ABI served in Python over any transport.

:class:`FakePlazerModule` gives :class:`plazer.transports.kmod.KmodTransport` the ``open``/``ioctl``/``close``
it would get from the kernel, and answers each ioctl as ``firmware/linux/plazer_drv.c`` does: the same checks
and errno values (reserved fields, lengths, configuration, timeouts), a configuration per open file, pixels
read from and positions written to the caller's buffers through the pointers in the structures, and the
frame records of ``read()``/``poll()``.  Behind it the ordinary host driver (:class:`plazer.device.Device`)
runs the frame on a simulated SoC, so a test drives the kmod transport end to end where the emulated ARM
Linux (which has no Python) cannot.

On a camera build the camera ioctls and the interrupt path are the module's too: :meth:`FakePlazerModule.
interrupt` is the frame-done interrupt (the hard handler, then the IRQ thread while the camera streams), so
a test plays sensor frames, calls it, and reads the camera records the driver would have published.
"""

from __future__ import annotations

import ctypes
import errno
import select

import numpy as np

from plazer import spec
from plazer.device import Device, DeviceError, Transport
from plazer.errors import PlazerError
from plazer.model import Config
from plazer.pixelformat import PixelFormat
from plazer.sensors import SCCBNoAnswer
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


_OFF = spec.Window(0, 0, 0, 0, spec.WindowAxis.OFF)
_FORMATS = frozenset(int(f) for f in PixelFormat)
_LASERS = frozenset(int(m) for m in spec.LaserMode)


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
        # the frame records (plazer_drv.c: seq, ready_seq, last_st, last_camera)
        self.seq = 0
        self.ready_seq = 0
        self.last_st = (0, 0, 0)  # frame_count, cycles, errors of the record
        self.last_camera: np.ndarray | None = None  # a camera record's positions, else None (host frame)
        # the camera (streaming, cam_* of plazer_drv.c)
        self.streaming = False
        self.cam_owner: dict | None = None  # the file that started the camera; its close stops it
        self.cam_cfg: tuple | None = None
        self.cam_fc = self.cam_pending = self.cam_errors = self.cam_records = self.cam_torn = 0
        rm = self.dev.regmap
        self._done, self._irq = rm.status.done.mask, rm.status.irq.mask
        self._irq_en, self._w1c = rm.ctrl.irq_en.mask, rm.errors.w1c_mask
        self._err_camera = rm.errors.camera.mask

    def open(self, path: str, flags: int) -> int:
        if path != self.path:
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", path)
        fd = self._next_fd
        self._next_fd += 1
        # a new file waits for the next frame, not for one finished before it existed
        self.files[fd] = {"config": None, "seen": self.ready_seq}
        return fd

    def close(self, fd: int) -> None:
        f = self.files.pop(fd)
        if self.cam_owner is f:  # the camera stops with the file that started it
            self._camera_off()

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
        if self.streaming:
            raise _fail(errno.EBUSY)  # the device refuses START while the camera is the source
        frame = np.frombuffer(ctypes.string_at(fr.pixels, fr.pixels_len), dtype=np.uint8).reshape(h, w, 3)
        self.dev.timeout_s = (fr.timeout_ms or DEFAULT_TIMEOUT_MS) / 1000
        try:
            self.dev.configure(cfg)
            got = self.dev.process_windows(frame, windows)
        except DeviceError as e:
            self.dev.abort()
            self._drop_results()  # the results areas hold part of the failed frame
            raise _fail(errno.ETIMEDOUT if "within" in str(e) or "stayed" in str(e) else errno.EIO) from e
        st = self.dev.status()
        self._publish(f["config"], (st.frame_count, st.cycles, self.dev.regs.errors.read_raw()), 1, None)
        self._copy_out(fr.positions, got)
        fr.frame_count, fr.cycles = st.frame_count, st.cycles
        return 0

    def _publish(self, last: tuple, st: tuple, frames: int, camera: np.ndarray | None) -> None:
        """plazer_publish: the frame RESULTS and read() return from now on, ``frames`` after the last one."""
        self.last, self.last_st, self.last_camera = last, st, camera
        self.seq = (self.seq + frames) & 0xFFFFFFFF or 1
        self.ready_seq = self.seq

    def _drop_results(self) -> None:
        self.last, self.last_camera, self.ready_seq = None, None, 0

    def _last_positions(self) -> np.ndarray:
        """plazer_copy_last: a camera record's buffer, or the results areas of the host frame."""
        if self.last_camera is not None:
            return self.last_camera
        return self._flat(self.dev.results())

    @staticmethod
    def _flat(got: tuple) -> np.ndarray:
        parts = [np.concatenate([p.columns, p.rows]) for p in got]
        return np.concatenate(parts).astype(np.uint16) if parts else np.zeros(0, np.uint16)

    @classmethod
    def _copy_out(cls, ptr: int, got: tuple | np.ndarray) -> None:
        """Every window's columns then rows, in window order, at ``ptr`` (the ABI's positions array)."""
        if ptr:
            data = np.ascontiguousarray(got if isinstance(got, np.ndarray) else cls._flat(got))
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
        self._copy_out(rs.positions, self._last_positions())
        rs.positions_written, rs.pos_frac_bits = n, self.dev.info.pos_frac_bits
        rs.width, rs.height = w, h
        self._report_windows(rs, windows)
        return 0

    @staticmethod
    def _report_windows(out: object, windows: tuple) -> None:
        for i in range(abi.PLAZER_IOC_MAX_WINDOWS):
            win = windows[i] if i < len(windows) else _OFF
            out.win_x0[i], out.win_y0[i], out.win_x1[i], out.win_y1[i] = win.x0, win.y0, win.x1, win.y1
            out.win_axis[i] = int(win.axis)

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
        us.frame_version = abi.PLAZER_FRAME_VERSION
        us.pipe_caps = regs.pipe_caps.read_raw()
        return 0

    def _clear_errors(self, f: dict, mask: ctypes.c_uint32) -> int:
        self.dev.regs.errors.write_raw(mask.value)
        return 0

    def _reset(self, f: dict, arg: object) -> int:
        self.dev.soft_reset()
        self.streaming = False  # the source is back at HOST
        self.cam_owner = None
        self._drop_results()
        return 0

    # ---- the camera (plazer_ioc_sccb, plazer_ioc_camera_*) ----------------------------------------------------
    def _sccb(self, f: dict, sc: abi.plazer_ioc_sccb) -> int:
        if sc.abi != abi.PLAZER_IOC_ABI_VERSION:
            raise _fail(errno.EPROTO)
        if not _zero(sc.pad0) or not _zero(sc.reserved) or sc.wide > 1 or sc.op not in (
                abi.PLAZER_SCCB_WRITE, abi.PLAZER_SCCB_READ):
            raise _fail(errno.EINVAL)
        if sc.device > 0x7F or sc.reg > (0xFFFF if sc.wide else 0xFF):
            raise _fail(errno.EINVAL)  # what the registers cannot carry, on any build (libplazer)
        if not self.dev.info.camera:
            raise _fail(errno.EOPNOTSUPP)
        op = spec.SCCBOp.READ if sc.op == abi.PLAZER_SCCB_READ else spec.SCCBOp.WRITE
        try:
            got = self.dev.sccb()._access(sc.device, sc.reg, sc.value, op, bool(sc.wide))
        except SCCBNoAnswer:
            raise _fail(errno.ENXIO) from None
        except DeviceError:
            raise _fail(errno.ETIMEDOUT) from None
        if op == spec.SCCBOp.READ:
            sc.value = got
        return 0

    def _camera_off(self) -> None:
        self.cam_owner = None
        if self.streaming:
            self.streaming = False
            self.dev.stop_camera()

    def _camera_start(self, f: dict, uc: abi.plazer_ioc_camera) -> int:
        if uc.abi != abi.PLAZER_IOC_ABI_VERSION:
            raise _fail(errno.EPROTO)
        if uc.pad0 or not _zero(uc.reserved):
            raise _fail(errno.EINVAL)
        if uc.format not in _FORMATS or uc.laser not in _LASERS or uc.swap > 1:
            raise _fail(errno.EINVAL)
        info = self.dev.info
        if not info.camera:
            raise _fail(errno.EOPNOTSUPP)
        if uc.laser == spec.LaserMode.ALTERNATE and not info.background:
            raise _fail(errno.ERANGE)
        if f["config"] is None:
            raise _fail(errno.EINVAL)
        cfg, w, h, windows = f["config"]
        self._camera_off()
        self.dev.configure(cfg)
        self._drop_results()  # camera frames overwrite the results areas
        self.cam_cfg = f["config"]
        self.cam_fc = self.dev.regs.frame_count.read_raw()
        self.cam_pending = self.cam_errors = self.cam_records = self.cam_torn = 0
        self.streaming = True
        # the packet output is a serial link's; here every frame's results are the records
        self.dev.start_camera(w, h, PixelFormat(uc.format), swap=bool(uc.swap), laser=spec.LaserMode(uc.laser),
                              windows=windows, stream=False)
        self.cam_owner = f
        self.dev.regs.ctrl.write_raw(self.dev.regs.ctrl.read_raw() | self._irq_en)
        return 0

    def _camera_stop(self, f: dict, arg: object) -> int:
        if not self.dev.info.camera:
            raise _fail(errno.EOPNOTSUPP)
        self.streaming = False
        self.cam_owner = None
        self.dev.stop_camera()
        regs = self.dev.regs
        regs.ctrl.write_raw(regs.ctrl.read_raw() & ~self._irq_en)
        self._ack()
        return 0

    def _camera_status(self, f: dict, us: abi.plazer_ioc_camera_status) -> int:
        if not self.dev.info.camera:
            raise _fail(errno.EOPNOTSUPP)
        regs = self.dev.regs
        size = regs.camera_size.read()
        us.abi = abi.PLAZER_IOC_ABI_VERSION
        us.streaming = int(self.streaming)
        us.ctrl = regs.camera_ctrl.read_raw()
        us.errors = self.cam_errors | regs.camera_status.read_raw()
        us.width, us.height = size.width, size.height
        us.period, us.frames = regs.camera_period.read_raw(), regs.camera_frames.read_raw()
        us.dropped = regs.camera_dropped.read_raw()
        us.records, us.torn = self.cam_records, self.cam_torn
        return 0

    def _ack(self) -> tuple[int, int, int]:
        """plazer_camera_ack: DONE and exactly the ERRORS flags that are set acknowledged (CAMERA_STATUS read
        first: ERRORS.CAMERA clears it), IRQ_EN re-armed while the camera streams."""
        regs = self.dev.regs
        st = regs.status.read_raw()
        if st & self._done:
            regs.status.write_raw(self._done)
        errs = regs.errors.read_raw() & self._w1c
        cam = regs.camera_status.read_raw() if errs & self._err_camera else 0
        if errs:
            regs.errors.write_raw(errs)
        if self.streaming:
            regs.ctrl.write_raw(regs.ctrl.read_raw() | self._irq_en)
        return st, errs, cam

    # ---- the interrupt (plazer_irq, plazer_irq_thread) --------------------------------------------------------
    def interrupt(self, timeout_s: float = 1.0) -> bool:
        """The device's interrupt as the module takes it: wait up to ``timeout_s`` of device time for the line,
        then the hard handler (STATUS read, the line silenced by dropping CTRL.IRQ_EN) and, while the camera
        streams, the IRQ thread (:meth:`_camera_frame`).  False when the line stayed low or was not ours."""
        if not self.dev.t.wait_irq(timeout_s):
            return False
        regs = self.dev.regs
        if not regs.status.read_raw() & self._irq:
            return False
        regs.ctrl.write_raw(regs.ctrl.read_raw() & ~self._irq_en)
        if self.streaming:
            self._camera_frame()
        return True

    def _camera_frame(self) -> None:
        """plazer_camera_frame: acknowledge, copy the frame out between two FRAME_COUNT reads, publish it unless
        it changed under the copy (counted in torn) or was published already."""
        st, errs, cam = self._ack()
        self.cam_pending |= errs
        self.cam_errors |= cam
        if not st & self._done:
            return  # an error alone: it goes with the next record
        regs = self.dev.regs
        before = regs.frame_count.read_raw()
        pos = self._flat(self.dev.results())
        fc = regs.frame_count.read_raw()
        if fc != before:
            self.cam_torn += 1  # the newer frame's DONE is set: its interrupt follows
            return
        if fc == self.cam_fc:
            return  # published already: it committed before an earlier copy began
        frames, self.cam_fc = (fc - self.cam_fc) & 0xFFFFFFFF, fc
        self._publish(self.cam_cfg, (fc, regs.cycles.read_raw(), self.cam_pending), frames, pos)
        self.cam_pending = 0
        self.cam_records += 1

    # ---- read() and poll() ----------------------------------------------------------------------------------
    def _readable(self, f: dict) -> bool:
        return bool(self.ready_seq) and self.ready_seq != f["seen"]

    def poll(self, fd: int) -> int:
        """What ``poll()`` reports: POLLIN | POLLRDNORM once a frame finished since this file last read one."""
        if fd not in self.files:
            raise _fail(errno.EBADF)
        return select.POLLIN | select.POLLRDNORM if self._readable(self.files[fd]) else 0

    def read(self, fd: int, length: int) -> bytes:
        """One whole frame record (plazer_read), or OSError: EAGAIN (nothing waiting: a blocking read would
        sleep, which a stand-in in the caller's thread cannot), EINVAL (the buffer is short; it stays)."""
        if fd not in self.files:
            raise _fail(errno.EBADF)
        f = self.files[fd]
        if not self._readable(f):
            raise _fail(errno.EAGAIN)
        cfg, w, h, windows = self.last
        pos = self._last_positions()
        hdr = abi.plazer_frame_header()
        size = ctypes.sizeof(hdr) + 2 * len(pos)
        if length < size:
            raise _fail(errno.EINVAL)
        hdr.version, hdr.size, hdr.sequence = abi.PLAZER_FRAME_VERSION, size, self.ready_seq
        hdr.frame_count, hdr.cycles, hdr.errors = self.last_st
        hdr.positions_written, hdr.pos_frac_bits = len(pos), self.dev.info.pos_frac_bits
        hdr.width, hdr.height, hdr.windows = w, h, len(windows)
        self._report_windows(hdr, windows)
        for i, win in enumerate(windows):
            if win.on:
                hdr.win_cols[i] = win.x1 - win.x0 if win.has_cols else 0
                hdr.win_rows[i] = win.y1 - win.y0 if win.has_rows else 0
        hdr.source = abi.PLAZER_FRAME_SOURCE_HOST if self.last_camera is None else abi.PLAZER_FRAME_SOURCE_CAMERA
        f["seen"] = self.ready_seq
        return bytes(hdr) + pos.astype("<u2").tobytes()
