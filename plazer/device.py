"""Host driver for a PLazeR SoC: the same operations as the C core (``firmware/``), over any transport.

::

    dev = Device.open(transport)             # checks ID and version, reads the capabilities
    dev.configure(threshold=60, sigma=1.5, taps=7, segment_mode=SegmentMode.STRONGEST)
    pos = dev.process(frame)                 # -> plazer.model.Positions, bit-exact with plazer.model
    dev.status(), dev.errors(), dev.clear_errors(), dev.abort(), dev.soft_reset()
    dev.regs.threshold.read(), dev.regs.errors.read().fifo_overflow   # typed registers (plazer.regs)

A :class:`Transport` is deliberately tiny - ``read32``/``write32`` of byte addresses - so a new link (the UART
bridge, an mmap of the DE1-SoC's lightweight bridge, ``/dev/plazer``) is a few lines.  The optional methods
have correct default implementations in terms of those two; a transport overrides them only to go faster
(the simulated SoC runs them in C), never to change which bus transactions happen.

Every register access here goes through :attr:`Device.regs` (:mod:`plazer.regs`, built from
:data:`plazer.regmap.REGMAP`): no address, offset or mask is written in this module.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import spec
from .errors import ConfigError, FrameError, PlazerError
from .model import Config, Positions, check_frame, kernel_from_sigma
from .regmap import COEFS, ID_MAGIC, pack_pixels, pixel_words
from .regs import Registers

__all__ = ["Transport", "Device", "DeviceInfo", "DeviceStatus", "DeviceError"]


class DeviceError(PlazerError):
    """The device is absent, incompatible, flagged an error, or did not finish in time."""


class Transport:
    """Bus access to one SoC.  Subclasses implement :meth:`read32` and :meth:`write32` (byte addresses)."""

    name = "transport"
    #: Whether :meth:`wait_irq` really waits for the interrupt line (else the driver polls STATUS).
    has_irq = False

    def read32(self, addr: int) -> int:
        raise NotImplementedError

    def write32(self, addr: int, value: int) -> None:
        raise NotImplementedError

    # -- optional, with defaults made of read32/write32 ----------------------------------------------------
    def write_burst(self, addr: int, words: Sequence[int]) -> None:
        """Write every word to the same address (a FIFO port), in order."""
        for w in words:
            self.write32(addr, int(w))

    def read_block(self, addr: int, n: int) -> np.ndarray:
        """Read ``n`` consecutive words starting at ``addr`` (uint32 array)."""
        return np.array([self.read32(addr + 4 * i) for i in range(n)], dtype=np.uint32)

    def push_fifo(self, data_addr: int, level_addr: int, depth: int, words: np.ndarray) -> None:
        """Push ``words`` into a FIFO port without overflowing it: read the level, write the free space, repeat.

        This loop is the firmware's pixel push (the C core does the same); it is here so a transport that runs
        it in faster code still makes exactly these transactions.
        """
        i, n = 0, len(words)
        while i < n:
            free = depth - self.read32(level_addr)
            if free > 0:
                k = min(free, n - i)
                self.write_burst(data_addr, words[i:i + k])
                i += k

    def wait_irq(self, timeout_s: float) -> bool:
        """Wait until the IRQ line is high or ``timeout_s`` of device time passed; True if it fired."""
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
        self.t.push_fifo(regs.pixel.addr, regs.fifo_level.addr, info.fifo_depth, words)
        self._shape = (w, h)

    def wait(self) -> None:
        """Wait for DONE (by IRQ when the transport has one, else by polling); raise on errors or timeout."""
        st = self._wait_done()
        errs = self.errors()
        if errs:
            raise DeviceError(f"device flagged {', '.join(sorted(errs))}")
        if not st.done:
            raise DeviceError(f"frame not done within {self.timeout_s} s of device time (STATUS {int(st):#x})")

    def _wait_done(self) -> object:
        if self.use_irq:
            self.t.wait_irq(self.timeout_s)
            return self.regs.status.read()
        deadline = time.monotonic() + max(self.timeout_s, 5.0)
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
