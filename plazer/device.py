"""Host driver for a PLazeR SoC: the same operations as the C core (``firmware/``), over any transport.

::

    dev = Device.open(transport)             # checks ID and version, reads the capabilities
    dev.configure(threshold=60, sigma=1.5, taps=7, segment_mode=SegmentMode.STRONGEST)
    pos = dev.process(frame)                 # -> plazer.model.Positions, bit-exact with plazer.model
    dev.status(), dev.errors(), dev.clear_errors(), dev.abort(), dev.soft_reset()
    dev.regs.threshold.read(), dev.regs.errors.read().fifo_overflow   # typed registers (plazer.regs)

A :class:`Transport` is deliberately tiny - ``_read32``/``_write32`` of byte addresses - so a new link (the
UART bridge, an mmap of the DE1-SoC's lightweight bridge or a UIO device) is a few lines.  The bulk methods
have correct default implementations in terms of those two; a transport overrides them only to go faster
(the simulated SoC runs them in C), never to change which bus transactions happen.  The transports
themselves live in :mod:`plazer.transports`; :mod:`plazer.devices` resolves ``--device`` strings to them.

Every register access here goes through :attr:`Device.regs` (:mod:`plazer.regs`, built from
:data:`plazer.regmap.REGMAP`): no address, offset or mask is written in this module.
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
from .regmap import ADDR_BYTES, COEFS, ID_MAGIC, REGMAP, pack_pixels, pixel_words
from .regs import Registers

__all__ = ["Transport", "Device", "DeviceInfo", "DeviceStatus", "DeviceError", "BusError", "register_name",
           "fifo_timeout"]


class DeviceError(PlazerError):
    """The device is absent, incompatible, flagged an error, or did not finish in time."""


class BusError(DeviceError):
    """An access the bus refused: outside the register window, unaligned, or answered with a bus error."""

    def __init__(self, addr: int, why: str) -> None:
        super().__init__(f"bus error at {addr:#010x}: {why}")
        self.addr = addr


def register_name(address: int) -> str:
    """The register or window holding byte ``address`` (for messages), else its hex address."""
    for r in REGMAP.registers:
        if r.offset == address:
            return r.name
    for w in REGMAP.windows:
        if w.offset <= address < w.offset + w.size:
            return w.name if address == w.offset else f"{w.name}+{address - w.offset:#x}"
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
    #: Bytes of the register window: valid addresses are ``0 .. window_bytes - 4``, word aligned.
    window_bytes = ADDR_BYTES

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
        self.regs = Registers(transport)
        self.info: DeviceInfo | None = None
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
        regs = self.regs
        ident = regs.id.read()
        if ident != ID_MAGIC:
            raise DeviceError(f"no PLazeR SoC here: ID reads {ident:#010x}, expected {ID_MAGIC:#010x}")
        v = regs.version.read()
        major, minor = v.major, v.minor
        if major != spec.SPEC_VERSION_MAJOR:
            raise DeviceError(f"device implements spec {major}.{minor}, this driver {spec.SPEC_VERSION_MAJOR}.x")
        caps = regs.caps.read()
        self.info = DeviceInfo(
            version=(major, minor),
            max_width=caps.max_width,
            max_height=caps.max_height,
            taps=caps.taps,
            fifo_depth=regs.fifo_depth.read(),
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
        """Run one RGB888 frame through the device and return its positions."""
        self.start(frame)
        self.wait()
        return self.results()

    def start(self, frame: np.ndarray) -> None:
        """Program the frame size, START, and push the frame's pixels through the pixel port."""
        info = self._need_info()
        if self.config is None:
            self.configure()
        frame = check_frame(frame)
        h, w = frame.shape[:2]
        if w > info.max_width or h > info.max_height:
            raise FrameError(f"frame is {w}x{h}; this device takes up to {info.max_width}x{info.max_height}")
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

    def results(self) -> Positions:
        """Positions of the last committed frame (read from the COLS and ROWS windows)."""
        w, h = self._shape
        cols = self.t.read_block(self.regs.cols.addr, (w + 1) // 2).astype("<u4").view("<u2")[:w]
        rows = self.t.read_block(self.regs.rows.addr, (h + 1) // 2).astype("<u4").view("<u2")[:h]
        return Positions(columns=cols.astype(np.uint16), rows=rows.astype(np.uint16))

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

    def _need_info(self) -> DeviceInfo:
        if self.info is None:
            self.probe()
        return self.info

    def _check_idle(self, what: str) -> None:
        if self.regs.status.busy.read():
            raise DeviceError(f"cannot {what}: the device is busy with a frame (abort() or soft_reset())")


def _status_names(st: object) -> str:
    """STATUS's set flags for a message, e.g. ``BUSY`` or ``DONE|IRQ``."""
    return "|".join(n for n, v in st.as_dict().items() if v) or "idle"
