"""Host driver for a PLazeR SoC: the same operations as the C core (``firmware/``), over any transport.

::

    dev = Device.open(transport)             # checks ID and version, reads the capabilities, takes their map
    dev.configure(threshold=60, sigma=1.5, taps=7, segment_mode=SegmentMode.STRONGEST)
    pos = dev.process(frame)                 # -> plazer.model.Positions, bit-exact with plazer.model
    cols, rows = dev.process_windows(frame, [Window(0, 0, 640, 240, WindowAxis.COLS),
                                             Window(0, 240, 640, 480, WindowAxis.ROWS)])
    dev.status(), dev.errors(), dev.clear_errors(), dev.abort(), dev.soft_reset()
    dev.regs.threshold.read(), dev.regs.errors.read().fifo_overflow   # typed registers (plazer.regs)

A :class:`Transport` is deliberately tiny - ``_read32``/``_write32`` of byte addresses - so a new link (the
UART bridge, an mmap of the DE1-SoC's lightweight bridge or a UIO device) is a few lines.  The bulk methods
have correct default implementations in terms of those two; a transport overrides them only to go faster
(the simulated SoC runs them in C), never to change which bus transactions happen.  The transports
themselves live in :mod:`plazer.transports`; :mod:`plazer.devices` resolves ``--device`` strings to them.

Every register access here goes through :attr:`Device.regs` (:mod:`plazer.regs`, built from the map of the
device's build, :func:`plazer.regmap.for_build` of what CAPS and PIPE_CAPS report): no address, offset or
mask is written in this module.  One driver thus decodes any bitstream of the same spec major version.
"""

from __future__ import annotations

import abc
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import spec
from .errors import ConfigError, FrameError, PlazerError
from .model import Config, Positions, check_frame, kernel_from_sigma
from .pixelformat import PixelFormat
from .regmap import ADDR_BYTES, COEFS, ID_MAGIC, REGMAP, RegisterMap, for_build, pack_pixels, pixel_words
from .regs import Registers
from .sensors import SCCBNoAnswer, Sensor, SensorMode
from .sensors import configure as configure_sensor

__all__ = ["Transport", "Device", "DeviceInfo", "DeviceStatus", "DeviceError", "BusError", "register_name",
           "fifo_timeout"]


class DeviceError(PlazerError):
    """The device is absent, incompatible, flagged an error, or did not finish in time."""


class BusError(DeviceError):
    """An access the bus refused: outside the register window, unaligned, or answered with a bus error."""

    def __init__(self, addr: int, why: str) -> None:
        super().__init__(f"bus error at {addr:#010x}: {why}")
        self.addr = addr


def register_name(address: int, rm: RegisterMap = REGMAP) -> str:
    """The register or results area holding byte ``address`` (for messages), else its hex address."""
    for r in rm.registers:
        if r.offset == address:
            return r.name
    for a in rm.areas:
        if a.offset <= address < a.offset + a.size:
            return a.name if address == a.offset else f"{a.name}+{address - a.offset:#x}"
    return f"{address:#06x}"


class Transport(abc.ABC):
    """Bus access to one SoC: 32-bit reads and writes of byte addresses inside its register window.

    The public methods check every address against the window first, so an access outside it is a
    :class:`BusError` on every link - simulated, serial, mapped or kernel - and never reaches a bus that would
    alias it onto a register.  A subclass implements :meth:`_read32` and :meth:`_write32`; the bulk methods
    have correct defaults made of those two and are overridden only to go faster (the simulated SoC runs them
    in C), never to change which bus transactions happen.  Every wait has a timeout and ends in a
    :class:`DeviceError` naming the register it watched and the value it last saw.
    """

    name = "transport"
    #: Whether :meth:`wait_irq` really waits for the interrupt line (else the driver polls STATUS).
    has_irq = False
    #: Bytes of the register window: valid addresses are ``0 .. window_bytes - 4``, word aligned.  Until the
    #: device's build is known it is the default build's address space; :meth:`use_map` sets the build's.
    window_bytes = ADDR_BYTES
    #: Bytes the link itself reaches (a mapping's length), or None when only the build limits it.
    reach_bytes: int | None = None

    def use_map(self, rm: RegisterMap) -> None:
        """Check addresses against ``rm``'s address space from now on (the device's build, once probed), so an
        address past the build's results is a :class:`BusError` on every link, whatever the link could reach."""
        self.window_bytes = rm.addr_bytes if self.reach_bytes is None else min(self.reach_bytes, rm.addr_bytes)

    def check_window(self, addr: int, words: int = 1) -> None:
        """Raise :class:`BusError` unless ``words`` consecutive words from ``addr`` lie inside the window."""
        if addr % 4:
            raise BusError(addr, "address not word aligned")
        end = addr + 4 * max(words, 1)
        if addr < 0 or end > self.window_bytes:
            bad = addr if not 0 <= addr < self.window_bytes else self.window_bytes
            raise BusError(bad, f"outside the register window 0x0000-{self.window_bytes - 1:#06x}")

    # -- the public, checked API ---------------------------------------------------------------------------
    def read32(self, addr: int) -> int:
        self.check_window(addr)
        return self._read32(addr)

    def write32(self, addr: int, value: int) -> None:
        self.check_window(addr)
        self._write32(addr, int(value) & 0xFFFFFFFF)

    def write_burst(self, addr: int, words: Sequence[int]) -> None:
        """Write every word to the same address (a FIFO port), in order."""
        self.check_window(addr)
        self._write_burst(addr, words)

    def read_block(self, addr: int, n: int) -> np.ndarray:
        """Read ``n`` consecutive words starting at ``addr`` (uint32 array)."""
        self.check_window(addr, n)
        return self._read_block(addr, n)

    def push_fifo(self, data_addr: int, level_addr: int, depth: int, words: np.ndarray,
                  timeout_s: float = 1.0) -> None:
        """Push ``words`` into a FIFO port without overflowing it: read the level, write the free space, repeat.

        This loop is the firmware's pixel push (the C core does the same).  ``timeout_s`` bounds the time
        without progress (the level staying at ``depth``); then :class:`DeviceError` names the level register.
        """
        self.check_window(data_addr)
        self.check_window(level_addr)
        self._push_fifo(data_addr, level_addr, depth, np.asarray(words, dtype=np.uint32), timeout_s)

    def can_read(self, addr: int) -> bool:
        """Whether a read of ``addr`` can be made here at all (a link that shows only some registers, such as
        the kernel module's ioctl ABI, says which); reads of unmapped addresses are still possible."""
        return True

    def wait_irq(self, timeout_s: float) -> bool:
        """Wait until the IRQ line is high or ``timeout_s`` of device time passed; True if it fired."""
        raise DeviceError(f"the {self.name} transport has no interrupt line; poll STATUS instead")

    # -- what a subclass provides ---------------------------------------------------------------------------
    @abc.abstractmethod
    def _read32(self, addr: int) -> int:
        """One read of a checked, in-window address."""

    @abc.abstractmethod
    def _write32(self, addr: int, value: int) -> None:
        """One write of a checked, in-window address (``value`` already masked to 32 bits)."""

    def _write_burst(self, addr: int, words: Sequence[int]) -> None:
        for w in words:
            self._write32(addr, int(w) & 0xFFFFFFFF)

    def _read_block(self, addr: int, n: int) -> np.ndarray:
        return np.array([self._read32(addr + 4 * i) for i in range(n)], dtype=np.uint32)

    def _push_fifo(self, data_addr: int, level_addr: int, depth: int, words: np.ndarray, timeout_s: float) -> None:
        i, n = 0, len(words)
        last = time.monotonic()
        while i < n:
            level = self._read32(level_addr)
            free = depth - level
            if free > 0:
                k = min(free, n - i)
                self._write_burst(data_addr, words[i:i + k])
                i += k
                last = time.monotonic()
            elif time.monotonic() - last > timeout_s:
                raise fifo_timeout(level_addr, level, depth, i, n, f"{timeout_s} s")

    def close(self) -> None:  # noqa: B027 - optional: most links hold something, the base holds nothing
        """Release the link (port, mapping, file); the default has nothing to release."""

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def fifo_timeout(level_addr: int, level: int, depth: int, pushed: int, total: int, waited: str) -> DeviceError:
    """The error of a FIFO push that made no progress: which register, what it read, how far the push got."""
    return DeviceError(f"{register_name(level_addr)} stayed at {level} (depth {depth}) for {waited}: the device "
                       f"takes no more pixels ({pushed} of {total} words pushed)")


@dataclass(frozen=True)
class DeviceInfo:
    version: tuple[int, int]
    max_width: int
    max_height: int
    taps: int
    fifo_depth: int
    windows: int = spec.DEFAULT_WINDOWS
    pos_frac_bits: int = spec.DEFAULT_GEOMETRY.pos_frac_bits
    camera: bool = False  # a camera input (CAMERA_*, SCCB_* registers)
    background: bool = False  # a background store for ALTERNATE laser frames
    packets: bool = False  # a results-packet output (CAMERA_CTRL.STREAM)

    @property
    def geometry(self) -> spec.Geometry:
        return spec.Geometry(self.max_width, self.max_height)


@dataclass(frozen=True)
class DeviceStatus:
    busy: bool
    done: bool
    error: bool
    irq: bool
    errors: frozenset
    frame_count: int
    cycles: int
    stall_cycles: int
    fifo_level: int


class Device:
    """One PLazeR SoC behind a :class:`Transport`."""

    def __init__(self, transport: Transport) -> None:
        self.t = transport
        self.regmap: RegisterMap = REGMAP  # until probed: the registers every build has are where they are
        self.regs = Registers(transport)
        self.info: DeviceInfo | None = None
        self.windows: tuple[spec.Window, ...] | None = None  # what WIN0.. hold (None: their reset values)
        self._shape = (0, 0)  # the last frame started
        self.config: Config | None = None
        self.use_irq = transport.has_irq
        self.timeout_s = 1.0  # device time for one frame; a 640x480 frame needs ~2 ms at 150 MHz

    @classmethod
    def open(cls, transport: Transport) -> Device:
        dev = cls(transport)
        dev.probe()
        return dev

    # ---- probe / configure ------------------------------------------------------------------------------
    def probe(self) -> DeviceInfo:
        """Check ID and VERSION, read CAPS and PIPE_CAPS and take the register map of that build.

        A device of another spec major version is refused (:class:`DeviceError` naming both versions) before
        any other register is read: its capabilities may not be where this driver looks for them."""
        regs = self.regs
        ident = regs.id.read()
        if ident != ID_MAGIC:
            raise DeviceError(f"no PLazeR SoC here: ID reads {ident:#010x}, expected {ID_MAGIC:#010x}")
        v = regs.version.read()
        major, minor = v.major, v.minor
        if major != spec.SPEC_VERSION_MAJOR:
            raise DeviceError(f"device implements spec {major}.{minor}, this driver spec "
                              f"{spec.SPEC_VERSION_MAJOR}.x: use a driver of spec {major}")
        caps, pipe = regs.caps.read(), regs.pipe_caps.read()
        try:
            geometry = spec.Geometry(int(caps.max_width), int(caps.max_height))
            rm = for_build(geometry, int(pipe.taps), int(pipe.windows), camera=bool(pipe.camera),
                           background=bool(pipe.background), packets=bool(pipe.packets))
        except ValueError as e:
            raise DeviceError(f"device reports an impossible build (CAPS {int(caps):#010x}, PIPE_CAPS "
                              f"{int(pipe):#010x}): {e}") from None
        if pipe.pos_frac_bits != geometry.pos_frac_bits:
            raise DeviceError(f"device reports {pipe.pos_frac_bits} position fraction bits for a {geometry} "
                              f"build; spec {spec.SPEC_VERSION_MAJOR} gives {geometry.pos_frac_bits}")
        self.regmap = rm
        self.regs = Registers(self.t, rm)
        self.t.use_map(rm)
        self.info = DeviceInfo(
            version=(major, minor),
            max_width=geometry.max_width,
            max_height=geometry.max_height,
            taps=rm.build.taps,
            fifo_depth=self.regs.fifo_depth.read(),
            windows=rm.build.windows,
            pos_frac_bits=geometry.pos_frac_bits,
            camera=rm.build.camera,
            background=rm.build.background,
            packets=rm.build.packets,
        )
        return self.info

    def configure(
        self,
        config: Config | None = None,
        *,
        threshold: int | None = None,
        sigma: float | None = None,
        taps: int | None = None,
        weight_mode: spec.WeightMode | None = None,
        segment_mode: spec.SegmentMode | None = None,
        min_weight: int | None = None,
        channel_weights: tuple | None = None,
        shift: int | None = None,
    ) -> Config:
        """Program the pipeline: a whole :class:`~plazer.model.Config`, or defaults overridden by keywords.

        Returns the configuration the device will run, padded to the device's taps: that is the one the
        model must be given to get the same positions.
        """
        info = self._need_info()
        base = config or Config()
        kw: dict = {}
        if threshold is not None:
            kw["threshold"] = threshold
        if min_weight is not None:
            kw["min_weight"] = min_weight
        if channel_weights is not None:
            kw["channel_weights"] = tuple(channel_weights)
        if weight_mode is not None:
            kw["weight_mode"] = weight_mode
        if segment_mode is not None:
            kw["segment_mode"] = segment_mode
        if sigma is not None or taps is not None or shift is not None:
            sh = base.shift if shift is None else shift
            kw["kernel"] = kernel_from_sigma(sigma if sigma is not None else spec.DEFAULT_SIGMA,
                                             taps if taps is not None else base.taps, sh)
            kw["shift"] = sh
        cfg = Config(**{**base.__dict__, **kw}) if kw else base
        if cfg.taps > info.taps:
            raise ConfigError(f"a {cfg.taps}-tap kernel does not fit this device ({info.taps} taps)")
        cfg = cfg.padded(info.taps)
        self._check_idle("configure")
        regs = self.regs
        regs.threshold.write(cfg.threshold)
        regs.min_weight.write(cfg.min_weight)
        r, g, b = cfg.channel_weights
        regs.channel_weights.write(r=r, g=g, b=b)
        regs.coef_shift.write(cfg.shift)
        half = cfg.taps // 2
        for d, coef in enumerate(COEFS):
            regs[coef.name].write(cfg.kernel[half + d] if d <= half else 0)
        self._write_ctrl(cfg)
        self.config = cfg
        return cfg

    def ctrl_fields(self, cfg: Config) -> dict:
        """CTRL's stored fields for ``cfg`` (what every CTRL write of this driver carries besides a strobe)."""
        return {"weight_mode": cfg.weight_mode, "segment_mode": cfg.segment_mode, "irq_en": int(self.use_irq)}

    def _write_ctrl(self, cfg: Config, **strobes: int) -> None:
        self.regs.ctrl.write(**self.ctrl_fields(cfg), **strobes)

    # ---- frames -------------------------------------------------------------------------------------------
    def process(self, frame: np.ndarray) -> Positions:
        """Run one RGB888 frame through the device and return its positions over the whole frame (window 0
        over the frame with both axes, the other windows off)."""
        self.start(frame)
        self.wait()
        whole = self.results()[0]
        return Positions(whole.columns, whole.rows, whole.frac_bits)

    def process_windows(self, frame: np.ndarray, windows: Sequence[spec.Window] | None = None
                        ) -> tuple[Positions, ...]:
        """Run one frame measured in ``windows`` (WIN0, WIN1, ... in order; ``None``: the whole frame): one
        :class:`Positions` per window that is on, as :func:`plazer.model.process_windows` gives them."""
        self.start(frame, windows)
        self.wait()
        return self.results()

    def check_windows(self, windows: Sequence[spec.Window], width: int, height: int) -> tuple[spec.Window, ...]:
        """``windows`` as this device would run them on a ``width`` x ``height`` frame, or ConfigError: no more
        than the build has, at least one on, every one that is on inside the frame."""
        info = self._need_info()
        windows = tuple(windows)
        if len(windows) > info.windows:
            raise ConfigError(f"{len(windows)} windows given; this device has {info.windows}")
        on = [w for w in windows if w.axis != spec.WindowAxis.OFF]
        if not on:
            raise ConfigError("at least one window must be on (axis cols, rows or both)")
        for w in on:
            w.check(width, height)
        return windows

    def set_windows(self, windows: Sequence[spec.Window], width: int, height: int) -> None:
        """Program WIN0.. with ``windows`` (the rest OFF), every frame: a write behind the driver's back (a
        bring-up tool) cannot make the driver read the results of other windows than the frame ran with."""
        windows = self.check_windows(windows, width, height)
        full = windows + (_OFF,) * (self.info.windows - len(windows))
        self._check_idle("program windows")
        for n, w in enumerate(full):
            x, y, axis = (self.regs[r.name] for r in self.regmap.window_registers(n))
            x.write(x0=w.x0, x1=w.x1)
            y.write(y0=w.y0, y1=w.y1)
            axis.write(axis=w.axis)
        self.windows = full

    def start(self, frame: np.ndarray, windows: Sequence[spec.Window] | None = None) -> None:
        """Program the frame size and the windows, START, and push the frame's pixels through the pixel port."""
        info = self._need_info()
        if self.config is None:
            self.configure()
        frame = check_frame(frame)
        h, w = frame.shape[:2]
        if w > info.max_width or h > info.max_height:
            raise FrameError(f"frame is {w}x{h}; this device takes up to {info.max_width}x{info.max_height}")
        windows = (spec.Window.full(w, h),) if windows is None else tuple(windows)
        self.set_windows(windows, w, h)
        self._check_idle("start a frame")
        regs = self.regs
        regs.frame_width.write(w)
        regs.frame_height.write(h)
        self.clear_errors()
        self._write_ctrl(self.config, start=1)
        words = pack_pixels(frame)
        assert len(words) == pixel_words(w, h)
        self.t.push_fifo(regs.pixel.addr, regs.fifo_level.addr, info.fifo_depth, words, self.timeout_s)
        self._shape = (w, h)

    def wait(self) -> None:
        """Wait for DONE (by IRQ when the transport has one, else by polling STATUS); raise on errors or timeout.

        The timeout is :attr:`timeout_s` of device time; on expiry the :class:`DeviceError` names the register
        watched (the IRQ line or STATUS) and the STATUS value last read.
        """
        st = self._wait_done()
        errs = self.errors()
        if errs:
            raise DeviceError(f"device flagged {', '.join(sorted(errs))}")
        if not st.done:
            raise DeviceError(f"frame not done within {self.timeout_s} s of device time: STATUS reads "
                              f"{int(st):#010x} ({_status_names(st)})")

    def _wait_done(self) -> object:
        if self.use_irq:
            # Simulated links count the wait in device time, so only a real interrupt ends it early; a wake-up
            # that finds neither DONE nor ERROR (an event left from before) waits again for the rest.
            deadline = time.monotonic() + self.timeout_s
            remaining = self.timeout_s
            while True:
                fired = self.t.wait_irq(remaining)
                st = self.regs.status.read()
                remaining = deadline - time.monotonic()
                if st.done or st.error or not fired or remaining <= 0:
                    break
            if not fired:
                raise DeviceError(f"IRQ line stayed low for {self.timeout_s} s of device time: STATUS reads "
                                  f"{int(st):#010x} ({_status_names(st)})")
            return st
        # Polling counts wall time: on hardware device time is wall time; a slow simulator has an IRQ line.
        deadline = time.monotonic() + self.timeout_s
        while True:
            st = self.regs.status.read()
            if st.done or st.error or time.monotonic() > deadline:
                return st

    def results(self) -> tuple[Positions, ...]:
        """Positions of the last committed frame, one per window that was on (read from its results areas:
        only the words that hold its columns x0..x1-1 and rows y0..y1-1)."""
        frac = self._need_info().pos_frac_bits
        # not programmed since the reset: WIN0 is the whole frame (X1 = Y1 = 0), the others off
        windows = self.windows if self.windows is not None else (spec.Window.full(*self._shape),)
        out = []
        for n, win in enumerate(windows):
            if win.axis == spec.WindowAxis.OFF:
                continue
            cols = self._read_area(n, "COLS", win.x0, win.x1) if win.axis & spec.WindowAxis.COLS else _EMPTY
            rows = self._read_area(n, "ROWS", win.y0, win.y1) if win.axis & spec.WindowAxis.ROWS else _EMPTY
            out.append(Positions(columns=cols, rows=rows, frac_bits=frac, window=win))
        return tuple(out)

    def _read_area(self, window: int, axis: str, first: int, end: int) -> np.ndarray:
        """Positions ``first..end-1`` of one results area (two to a word)."""
        area = self.regmap.area(window, axis)
        w0, w1 = first // 2, (end + 1) // 2
        words = self.t.read_block(area.offset + 4 * w0, w1 - w0)
        pos = words.astype("<u4").view("<u2")
        return pos[first - 2 * w0:end - 2 * w0].astype(np.uint16)

    # ---- status and recovery ------------------------------------------------------------------------------
    def status(self) -> DeviceStatus:
        regs = self.regs
        st = regs.status.read()
        return DeviceStatus(
            busy=bool(st.busy),
            done=bool(st.done),
            error=bool(st.error),
            irq=bool(st.irq),
            errors=frozenset(self.errors()),
            frame_count=regs.frame_count.read(),
            cycles=regs.cycles.read(),
            stall_cycles=regs.stall_cycles.read(),
            fifo_level=regs.fifo_level.read(),
        )

    def errors(self) -> set[str]:
        """Names of the ERRORS flags that are set (as in docs/registers.md)."""
        return self.regs.errors.read().flags()

    def clear_errors(self) -> None:
        self.regs.errors.clear_all()

    def abort(self) -> None:
        self._write_ctrl(self.config or Config(), abort=1)

    def soft_reset(self) -> None:
        """Reset the SoC to its power-on state; the configuration must be programmed again."""
        self.regs.ctrl.write(soft_reset=1)
        self.config = None
        self.windows = None

    # ---- camera -------------------------------------------------------------------------------------------
    def sccb(self) -> RegisterSCCB:
        """The sensor's configuration bus through SCCB_DEVICE / SCCB_CMD / SCCB_STATUS (a
        :class:`plazer.sensors.SCCBBus`, for :func:`plazer.sensors.configure`)."""
        self._need_camera("reach a sensor")
        return RegisterSCCB(self.regs)

    def start_camera(self, width: int, height: int, fmt: PixelFormat, *, swap: bool = False,
                     laser: spec.LaserMode = spec.LaserMode.ON,
                     windows: Sequence[spec.Window] | None = None, stream: bool = True) -> None:
        """Make the camera the frame source: every frame the sensor sends (``width`` x ``height`` pixels, as
        the pipeline sees them) is measured with the configuration and ``windows``, its results committed
        to the windows (STATUS.DONE, the IRQ) and, with ``stream`` on a build with a packet output, sent as a
        packet.  The configuration must have been programmed (:meth:`configure`)."""
        info = self._need_camera("start the camera")
        if self.config is None:
            self.configure()
        if not (1 <= width <= info.max_width and 1 <= height <= info.max_height):
            raise ConfigError(f"camera frame {width}x{height} does not fit this device "
                              f"({info.max_width}x{info.max_height})")
        if stream and not info.packets:
            raise ConfigError("this device has no packet output: read the results from the windows instead")
        if laser == spec.LaserMode.ALTERNATE and not info.background:
            raise ConfigError("this device has no background store for alternate laser frames")
        windows = (spec.Window.full(width, height),) if windows is None else tuple(windows)
        self.stop_camera()
        self.set_windows(windows, width, height)
        regs = self.regs
        regs.frame_width.write(width)
        regs.frame_height.write(height)
        self.clear_errors()
        regs.camera_ctrl.write(source=spec.FrameSource.CAMERA, format=fmt, swap=int(swap), laser=laser,
                               stream=int(stream))
        self._shape = (width, height)

    def stop_camera(self) -> None:
        """Back to host-fed frames (the frame in the pipeline is dropped); the laser is left as it was."""
        self._need_camera("stop the camera")
        ctrl = self.regs.camera_ctrl
        ctrl.write(**{**ctrl.read().as_dict(), "source": spec.FrameSource.HOST, "stream": 0})

    def camera_status(self) -> dict:
        """What the camera input measured and counted, and its sticky errors."""
        self._need_camera("read the camera")
        regs = self.regs
        size = regs.camera_size.read()
        return {"width": size.width, "height": size.height, "period_clocks": regs.camera_period.read(),
                "frames": regs.camera_frames.read(), "dropped": regs.camera_dropped.read(),
                "errors": regs.camera_status.read().flags()}

    def start_live(self, sensor: Sensor, mode: SensorMode, config: Config | None = None, *,
                   windows: Sequence[spec.Window] | None = None, laser: spec.LaserMode = spec.LaserMode.ON,
                   sleep: object = None) -> int:
        """Everything a live sensor needs, in the order a real one needs it: the build checked for a camera
        input, a packet output, room for the mode's frames and (``laser`` ALTERNATE) a background store;
        the sensor's ID checked and the mode's table run over SCCB (:func:`plazer.sensors.configure`;
        ``sleep`` for the table's delays); the pipeline configured; the camera made the frame source with
        its results streamed.  Returns the number of sensor registers written.  The same call configures a
        board and the simulated SoC."""
        info = self._need_info()
        if not info.camera or not info.packets:
            raise ConfigError("this device was built without a camera input and packet output "
                              "(plazer build --camera)")
        fw, fh = mode.frame
        if fw > info.max_width or fh > info.max_height:
            raise ConfigError(f"--mode {mode.name}: its {fw}x{fh} frames do not fit this device's build "
                              f"({info.max_width}x{info.max_height})")
        if laser == spec.LaserMode.ALTERNATE and not info.background:
            raise ConfigError("--laser alternate: this device's build has no background store")
        writes = configure_sensor(self.sccb(), sensor, mode, sleep=sleep)
        self.configure(config)
        self.start_camera(fw, fh, mode.fmt, swap=mode.swap, laser=laser, windows=windows)
        return writes

    def _need_camera(self, what: str) -> DeviceInfo:
        info = self._need_info()
        if not info.camera:
            raise DeviceError(f"cannot {what}: this device has no camera input (PIPE_CAPS.CAMERA is 0)")
        return info

    def _need_info(self) -> DeviceInfo:
        if self.info is None:
            self.probe()
        return self.info

    def _check_idle(self, what: str) -> None:
        if self.regs.status.busy.read():
            raise DeviceError(f"cannot {what}: the device is busy with a frame (abort() or soft_reset())")


class RegisterSCCB:
    """:class:`plazer.sensors.SCCBBus` through a camera build's SCCB registers: one SCCB_CMD write per access,
    then SCCB_STATUS polled until the access is done.

    The poll gives up after :attr:`timeout_s` of wall time *and* :attr:`min_polls` reads, so a slow
    simulated device (whose clocks pass only while it is polled) is not given up on too early.
    """

    timeout_s = 1.0
    # Every poll is a bus read, at least one device clock, so this many polls give the device the clocks of
    # the longest access whatever the wall clock does: a read of a 16-bit register is about 50 SCCB bits at
    # 100 kHz (0.5 ms), 100000 clocks at 200 MHz, the fastest pipeline clock a build runs at.
    min_polls = 100_000

    def __init__(self, regs: Registers) -> None:
        self.regs = regs
        self._device: tuple[int, bool] | None = None

    def _access(self, device: int, reg: int, value: int, op: spec.SCCBOp, wide: bool) -> int:
        if self._device != (device, wide):
            self.regs.sccb_device.write(address=device, wide=int(wide))
            self._device = (device, wide)
        self.regs.sccb_cmd.write(reg=reg, data=value, op=op, go=1)
        start, polls = time.monotonic(), 0
        while True:
            st = self.regs.sccb_status.read()
            polls += 1
            if not st.busy:
                break
            if polls >= self.min_polls and time.monotonic() - start > self.timeout_s:
                raise DeviceError(f"SCCB access to register 0x{reg:04X} did not finish: SCCB_STATUS reads "
                                  f"{int(st):#010x}")
        if st.nack:
            raise SCCBNoAnswer(f"SCCB device 0x{device:02X} did not answer")
        return int(st.data)

    def write(self, device: int, reg: int, value: int, *, wide: bool) -> None:
        self._access(device, reg, value, spec.SCCBOp.WRITE, wide)

    def read(self, device: int, reg: int, *, wide: bool) -> int:
        return self._access(device, reg, 0, spec.SCCBOp.READ, wide)


_EMPTY = np.zeros(0, dtype=np.uint16)
_OFF = spec.Window(0, 0, 0, 0, spec.WindowAxis.OFF)  # what WINn holds when not used


def _status_names(st: object) -> str:
    """STATUS's set flags for a message, e.g. ``BUSY`` or ``DONE|IRQ``."""
    return "|".join(n for n, v in st.as_dict().items() if v) or "idle"
