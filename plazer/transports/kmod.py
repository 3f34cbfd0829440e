"""``kmod:/dev/plazer``: the kernel module's misc device, through its versioned ioctl ABI.

The module owns the register window (it serialises frames between processes and waits on the interrupt), so
this link is not a raw bus: frames go through ``PLAZER_IOC_CONFIGURE`` + ``PLAZER_IOC_PROCESS`` and the
registers user space may see are the ones ``PLAZER_IOC_STATUS`` reports (ID, VERSION, CAPS, PIPE_CAPS,
FIFO_DEPTH, STATUS, ERRORS, FRAME_COUNT, CYCLES, STALL_CYCLES, FIFO_LEVEL).

The ABI is versioned: opening asks ``PLAZER_IOC_VERSION`` and refuses a module of another ABI (one of ABI 1
has no such ioctl and answers ENOTTY); every structure carries ``abi``, and the module answers EPROTO to a
caller of another version, so positions of one format are never read as another's.

Writes are the two the ABI has: ERRORS (``PLAZER_IOC_CLEAR_ERRORS`` with the written mask) and
CTRL.SOFT_RESET (``PLAZER_IOC_RESET``).  Any other register is reached with ``uio:`` or ``mem:`` instead.

On a camera build the sensor is reached through ``PLAZER_IOC_SCCB`` (:meth:`KmodTransport.sccb`, a
:class:`plazer.sensors.SCCBBus`), :meth:`KmodTransport.start_camera` makes the camera the frame source, and
every camera frame the module takes on its interrupt comes back from :meth:`KmodTransport.read_record`, one
``read()`` record each (:meth:`KmodTransport.readable` is ``poll()``).

The structures and numbers come from :mod:`plazer.transports.kmod_abi`, generated from
``firmware/include/uapi/plazer.h``.  ``ioctl`` and the opener are parameters so the tests can put a fake
module (:class:`plazer.sim.kmod.FakePlazerModule`) behind the same code.
"""

from __future__ import annotations

import ctypes
import errno
import os
import select
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import spec
from ..device import DeviceError, Transport, register_name
from ..devices import FrameResult, window_results
from ..model import Config, Positions, check_frame, process_windows
from ..pixelformat import PixelFormat
from ..regmap import REGMAP
from ..sensors import SCCBNoAnswer
from . import kmod_abi as abi

__all__ = ["KmodTransport", "KmodSCCB", "FrameRecord", "config_struct", "READABLE"]

_CAPS, _PIPE = REGMAP.caps, REGMAP.pipe_caps
_STATUS_FIELD = {"ID": "id", "VERSION": "version", "FIFO_DEPTH": "fifo_depth", "STATUS": "status",
                 "ERRORS": "errors", "FRAME_COUNT": "frame_count", "CYCLES": "cycles",
                 "STALL_CYCLES": "stall_cycles", "FIFO_LEVEL": "fifo_level"}
#: Registers the ABI reports (by address).
READABLE = frozenset(REGMAP.addr(n) for n in (*_STATUS_FIELD, "CAPS", "PIPE_CAPS"))
_SOFT_RESET = REGMAP.ctrl.soft_reset.mask
#: the PIPE_CAPS bits of what a build has beside the pipeline, which STATUS reports raw
_BUILD_CAPS = _PIPE.camera.mask | _PIPE.background.mask | _PIPE.packets.mask
#: bytes that hold any record read() returns
RECORD_MAX = ctypes.sizeof(abi.plazer_frame_header) + 2 * abi.PLAZER_FRAME_MAX_POSITIONS
_WHY = {errno.EINVAL: "bad value or not configured", errno.ERANGE: "exceeds what the device supports",
        errno.ETIMEDOUT: "the frame did not finish in time", errno.EIO: "the device flagged an error",
        errno.EAGAIN: "another user is processing a frame", errno.EFAULT: "bad buffer",
        errno.ENOTTY: "not a PLazeR device (unknown ioctl)",
        errno.EPROTO: "the module speaks another ioctl ABI version",
        errno.ENOSPC: "the positions buffer is too small",
        errno.EBUSY: "the camera is the frame source (stop it first)",
        errno.EOPNOTSUPP: "this device's build has no camera input",
        errno.ENXIO: "nobody answered on the SCCB"}


@dataclass(frozen=True)
class FrameRecord:
    """One record of ``read()``: its header (``struct plazer_frame_header``) and the positions of every window
    that was on, split as :func:`plazer.model.process_windows` gives them."""

    header: abi.plazer_frame_header
    windows: tuple[Positions, ...]

    @property
    def sequence(self) -> int:
        return self.header.sequence

    @property
    def camera(self) -> bool:
        return self.header.source == abi.PLAZER_FRAME_SOURCE_CAMERA


class KmodSCCB:
    """:class:`plazer.sensors.SCCBBus` through ``PLAZER_IOC_SCCB``: the module runs each access on the SoC's
    SCCB master and polls it to the end, so :func:`plazer.sensors.configure` works through ``/dev/plazer``."""

    def __init__(self, transport: KmodTransport) -> None:
        self.t = transport

    def _access(self, device: int, reg: int, value: int, op: int, wide: bool) -> int:
        sc = abi.plazer_ioc_sccb()
        sc.abi = abi.PLAZER_IOC_ABI_VERSION
        sc.device, sc.reg, sc.value, sc.op, sc.wide = device, reg, value, op, int(wide)
        self.t._call("PLAZER_IOC_SCCB", sc, no_answer=f"SCCB device 0x{device:02X} did not answer")
        return sc.value

    def write(self, device: int, reg: int, value: int, *, wide: bool) -> None:
        self._access(device, reg, value, abi.PLAZER_SCCB_WRITE, wide)

    def read(self, device: int, reg: int, *, wide: bool) -> int:
        return self._access(device, reg, 0, abi.PLAZER_SCCB_READ, wide)


def config_struct(cfg: Config, width: int, height: int,
                  windows: Sequence[spec.Window] | None = None) -> abi.plazer_ioc_config:
    """``struct plazer_ioc_config`` of a frame size, a pipeline configuration and the windows (None: one over
    the whole frame)."""
    c = abi.plazer_ioc_config()
    c.abi = abi.PLAZER_IOC_ABI_VERSION
    c.width, c.height = width, height
    windows = [spec.Window.full(width, height)] if windows is None else list(windows)
    if not 1 <= len(windows) <= abi.PLAZER_IOC_MAX_WINDOWS:
        raise DeviceError(f"{len(windows)} windows: the ABI takes 1..{abi.PLAZER_IOC_MAX_WINDOWS}")
    c.windows = len(windows)
    for i, w in enumerate(windows):
        c.win_x0[i], c.win_y0[i], c.win_x1[i], c.win_y1[i] = w.x0, w.y0, w.x1, w.y1
        c.win_axis[i] = int(w.axis)
    c.threshold, c.taps, c.shift = cfg.threshold, cfg.taps, cfg.shift
    c.weight_mode, c.segment_mode = int(cfg.weight_mode), int(cfg.segment_mode)
    c.min_weight = cfg.min_weight
    for i, w in enumerate(cfg.channel_weights):
        c.channel_weights[i] = w
    if cfg.taps > abi.PLAZER_IOC_MAX_TAPS:
        raise DeviceError(f"a {cfg.taps}-tap kernel exceeds the ABI's {abi.PLAZER_IOC_MAX_TAPS} taps")
    for i, k in enumerate(cfg.kernel):
        c.coef[i] = k
    return c


class KmodTransport(Transport):
    """``/dev/plazer`` (or ``path``); ``ioctl(fd, request, buffer)`` defaults to :func:`fcntl.ioctl`."""

    name = "kmod"

    def __init__(self, path: str = "/dev/plazer", *, ioctl: Callable | None = None,
                 opener: Callable[[str, int], int] = os.open, closer: Callable[[int], None] = os.close,
                 reader: Callable[[int, int], bytes] = os.read, poller: Callable[[int], int] | None = None
                 ) -> None:
        """``reader(fd, n)`` is :func:`os.read` and ``poller(fd)`` the ``poll()`` mask (default: a zero-timeout
        :func:`select.poll`); parameters, like ``ioctl``, so a fake module can stand behind them."""
        if ioctl is None:
            import fcntl

            ioctl = fcntl.ioctl
        self.path = path
        self._ioctl = ioctl
        self._closer = closer
        self._reader = reader
        self._poller = poller
        try:
            self._fd: int | None = opener(path, os.O_RDWR)
        except OSError as e:
            raise DeviceError(f"cannot open {path}: {e.strerror} (is the plazer module loaded?)") from e
        self.abi_version = self._version()

    def _version(self) -> int:
        """The module's ABI version, or DeviceError when it is not the one this transport speaks."""
        v = ctypes.c_uint32(0)
        try:
            self._ioctl(self._fd, abi.PLAZER_IOC_VERSION, v)
        except OSError as e:
            self.close()
            if e.errno == errno.ENOTTY:
                raise DeviceError(f"{self.path}: the module speaks ioctl ABI 1 (no PLAZER_IOC_VERSION); this "
                                  f"host speaks ABI {abi.PLAZER_IOC_ABI_VERSION}: load the module of this "
                                  "release") from e
            raise DeviceError(f"{self.path}: PLAZER_IOC_VERSION failed: {e.strerror}") from e
        if v.value != abi.PLAZER_IOC_ABI_VERSION:
            self.close()
            raise DeviceError(f"{self.path}: the module speaks ioctl ABI {v.value}, this host ABI "
                              f"{abi.PLAZER_IOC_ABI_VERSION}")
        return v.value

    # ---- the ABI --------------------------------------------------------------------------------------------------
    def _call(self, name: str, arg: object, *, no_answer: str | None = None) -> None:
        try:
            self._ioctl(self._fd, abi.IOCTLS[name], arg)
        except OSError as e:
            if no_answer and e.errno == errno.ENXIO:
                raise SCCBNoAnswer(no_answer) from e
            code = errno.errorcode.get(e.errno, str(e.errno))
            why = _WHY.get(e.errno, e.strerror or "")
            extra = ""
            if e.errno in (errno.ETIMEDOUT, errno.EIO) and name != "PLAZER_IOC_STATUS":
                st = self.status()
                extra = f"; STATUS reads {st.status:#010x}, ERRORS {st.errors:#010x}"
            raise DeviceError(f"{self.path}: {name} failed with {code} ({why}){extra}") from e

    def status(self) -> abi.plazer_ioc_status:
        st = abi.plazer_ioc_status()
        self._call("PLAZER_IOC_STATUS", st)
        return st

    def run(self, frame: np.ndarray, config: Config, *, name: str = "kmod", timeout_ms: int = 0,
            windows: Sequence[spec.Window] | None = None) -> FrameResult:
        """One frame through ``PLAZER_IOC_CONFIGURE`` and ``PLAZER_IOC_PROCESS``, measured in ``windows`` (None:
        the whole frame); compared with the model on the configuration the device runs (padded to its taps)
        and the device's geometry."""
        frame = np.ascontiguousarray(check_frame(frame))
        h, w = frame.shape[:2]
        info = self.status()
        cfg = config if config.taps >= info.taps else config.padded(info.taps)
        wins = [spec.Window.full(w, h)] if windows is None else list(windows)
        self._call("PLAZER_IOC_CONFIGURE", config_struct(cfg, w, h, wins))
        on = [win for win in wins if win.axis != spec.WindowAxis.OFF]
        counts = [((win.x1 - win.x0) if win.axis & spec.WindowAxis.COLS else 0,
                   (win.y1 - win.y0) if win.axis & spec.WindowAxis.ROWS else 0) for win in on]
        out = np.zeros(max(1, sum(c + r for c, r in counts)), dtype=np.uint16)
        fr = abi.plazer_ioc_frame()
        fr.abi = abi.PLAZER_IOC_ABI_VERSION
        fr.pixels, fr.pixels_len = frame.ctypes.data, frame.nbytes
        fr.positions, fr.positions_len = out.ctypes.data, len(out)
        fr.timeout_ms = timeout_ms
        self._call("PLAZER_IOC_PROCESS", fr)
        got, k = [], 0
        for win, (nc, nr) in zip(on, counts, strict=True):
            got.append(Positions(columns=out[k:k + nc].copy(), rows=out[k + nc:k + nc + nr].copy(),
                                 frac_bits=fr.pos_frac_bits, window=win))
            k += nc + nr
        got = tuple(got)
        st = self.status()
        want = process_windows(frame, cfg, windows, geometry=spec.Geometry(info.max_width, info.max_height))
        result = window_results(windows, got)
        result.stats = {
            "device": name, "bit_exact": got == want, "width": w, "height": h,
            "pixels": w * h, "cycles": fr.cycles, "stall_cycles": st.stall_cycles, "frame_count": fr.frame_count,
        }
        return result

    # ---- the camera -------------------------------------------------------------------------------------------------
    def sccb(self) -> KmodSCCB:
        """The sensor's configuration bus through the module (EOPNOTSUPP on a build without a camera input)."""
        return KmodSCCB(self)

    def start_camera(self, config: Config, width: int, height: int, fmt: PixelFormat, *, swap: bool = False,
                     laser: spec.LaserMode = spec.LaserMode.ON,
                     windows: Sequence[spec.Window] | None = None) -> Config:
        """This file's configuration (``PLAZER_IOC_CONFIGURE``: the frame size as the pipeline sees it, the
        settings padded to the device's taps, ``windows``), then ``PLAZER_IOC_CAMERA_START``: from now on every
        sensor frame is a record for :meth:`read_record`.  Returns the configuration the device runs (the one
        to give the model)."""
        info = self.status()
        cfg = config if config.taps >= info.taps else config.padded(info.taps)
        self._call("PLAZER_IOC_CONFIGURE", config_struct(cfg, width, height, windows))
        cam = abi.plazer_ioc_camera()
        cam.abi = abi.PLAZER_IOC_ABI_VERSION
        cam.format, cam.swap, cam.laser = int(fmt), int(swap), int(laser)
        self._call("PLAZER_IOC_CAMERA_START", cam)
        return cfg

    def stop_camera(self) -> None:
        self._call("PLAZER_IOC_CAMERA_STOP", 0)

    def camera_status(self) -> abi.plazer_ioc_camera_status:
        cs = abi.plazer_ioc_camera_status()
        self._call("PLAZER_IOC_CAMERA_STATUS", cs)
        return cs

    # ---- the frame records of read() ------------------------------------------------------------------------------
    def readable(self) -> bool:
        """``poll()``: a record is waiting (a frame finished since this file last read one)."""
        if self._poller is not None:
            mask = self._poller(self._fd)
        else:
            p = select.poll()
            p.register(self._fd, select.POLLIN)
            mask = next((ev for _, ev in p.poll(0)), 0)
        return bool(mask & select.POLLIN)

    def read_record(self) -> FrameRecord:
        """One ``read()``: the newest frame finished since this file's last record (blocks unless the file is
        non-blocking; sequence gaps are frames missed)."""
        try:
            data = self._reader(self._fd, RECORD_MAX)
        except OSError as e:
            raise DeviceError(f"{self.path}: read failed with {errno.errorcode.get(e.errno, e.errno)} "
                              f"({e.strerror})") from e
        hdr = abi.plazer_frame_header.from_buffer_copy(data)
        if hdr.version != abi.PLAZER_FRAME_VERSION or hdr.size != len(data):
            raise DeviceError(f"{self.path}: a record of version {hdr.version}, {len(data)} bytes; this host reads "
                              f"version {abi.PLAZER_FRAME_VERSION}")
        pos = np.frombuffer(data, dtype="<u2", offset=ctypes.sizeof(hdr)).astype(np.uint16)
        out, k = [], 0
        for n in range(hdr.windows):
            axis = spec.WindowAxis(hdr.win_axis[n])
            if axis == spec.WindowAxis.OFF:
                continue
            win = spec.Window(hdr.win_x0[n], hdr.win_y0[n], hdr.win_x1[n], hdr.win_y1[n], axis)
            nc, nr = hdr.win_cols[n], hdr.win_rows[n]
            out.append(Positions(columns=pos[k:k + nc].copy(), rows=pos[k + nc:k + nc + nr].copy(),
                                 frac_bits=hdr.pos_frac_bits, window=win))
            k += nc + nr
        return FrameRecord(hdr, tuple(out))

    # ---- registers, as far as the ABI shows them -----------------------------------------------------------------
    def can_read(self, addr: int) -> bool:
        return addr in READABLE

    def _read32(self, addr: int) -> int:
        if addr not in READABLE:
            raise DeviceError(f"{register_name(addr)} is not reachable through {self.path}: the module reports "
                              "only the PLAZER_IOC_STATUS registers; use uio: or mem: for the others")
        st = self.status()
        name = register_name(addr)
        if name == "CAPS":
            return st.max_width << _CAPS.max_width.lsb | st.max_height << _CAPS.max_height.lsb
        if name == "PIPE_CAPS":
            return (st.taps << _PIPE.taps.lsb | st.windows << _PIPE.windows.lsb
                    | st.pos_frac_bits << _PIPE.pos_frac_bits.lsb | st.pipe_caps & _BUILD_CAPS)
        return int(getattr(st, _STATUS_FIELD[name]))

    def _write32(self, addr: int, value: int) -> None:
        name = register_name(addr)
        if name == "ERRORS":
            self._call("PLAZER_IOC_CLEAR_ERRORS", ctypes.c_uint32(value))
        elif name == "CTRL" and value == _SOFT_RESET:
            self._call("PLAZER_IOC_RESET", 0)
        else:
            raise DeviceError(f"writing {name} is not possible through {self.path}: the module takes only ERRORS "
                              "(clear) and CTRL.SOFT_RESET; use uio: or mem: for raw writes")

    def close(self) -> None:
        if self._fd is not None:
            self._closer(self._fd)
            self._fd = None
