"""A Python model of the SoC's register semantics, built from :data:`plazer.regmap.REGMAP`.

The model is what docs/architecture.md ("How firmware runs a frame") and docs/registers.md promise, written
as plain Python so a state machine can hold it next to the real SoC and compare them after every step:

- every field behaves as its access type says (RW storage, RO, W1C, PULSE reads 0, WO data port), with
  locked fields refusing a change while BUSY and raising ERRORS.BUSY_WRITE;
- a write that does not fit a register holding storage (a bit no field covers, a value above a field's
  limit) changes nothing, fires no strobe and raises ERRORS.BAD_VALUE;
- START is refused with BAD_CONFIG while the frame size is 0 or above CAPS, with START_BUSY while BUSY;
  a good START sets BUSY, clears DONE and expects ``pixel_words(W, H)`` words;
- PIXEL words with no frame armed, or past the frame's count, are dropped with PIXEL_IDLE;
- the frame's last word commits it (DONE, FRAME_COUNT + 1, each window's results areas show its positions,
  computed with :func:`plazer.model.process_windows` from the configuration and windows that were in the
  registers at START, as the build measures).  The positions go to the results buffer's back bank, which
  then comes to the front, so columns and rows outside the frame's windows read what the frame two commits
  earlier left there.  A window outside the frame drops it (ERRORS.FRAMING,
  PIPE_ERRORS.BAD_CONFIG), as the pipeline does;
- ABORT drops the frame, SOFT_RESET returns everything to its reset value, holes and results words past the
  build's areas read ``UNMAPPED_VALUE`` and raise ERRORS.UNMAPPED; registers of windows the build lacks read
  0 and refuse writes (BAD_VALUE).

Time is not modelled: a frame commits at once when its last word arrives, so the state machine lets the
simulated SoC run until it is quiet before it compares.  The model never raises an error bit it does not
know the hardware raises; a register or field it does not know is reported, not guessed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plazer import spec
from plazer.errors import ConfigError
from plazer.model import Config, process_windows
from plazer.regmap import UNMAPPED_VALUE, Access, Field, Register, for_build, pixel_words

__all__ = ["SoCModel", "Read", "UNKNOWN"]

UNKNOWN = None  # a read whose value the model cannot predict (live counters, results never committed)

# Registers whose value is live hardware state the model does not follow cycle by cycle.
_LIVE = {"CYCLES", "STALL_CYCLES"}


@dataclass(frozen=True)
class Read:
    """What a read returns according to the model: ``value`` (or UNKNOWN) and whether it is unmapped."""

    value: int | None
    unmapped: bool = False


class SoCModel:
    """Register-level model of one ``PlazerSoC(taps, max_width, max_height, windows, fifo_depth)``."""

    def __init__(self, *, taps: int, max_width: int, max_height: int, fifo_depth: int,
                 windows: int = spec.DEFAULT_WINDOWS) -> None:
        self.taps, self.max_width, self.max_height, self.fifo_depth = taps, max_width, max_height, fifo_depth
        self.n_windows = windows
        self.geometry = spec.Geometry(max_width, max_height)
        self.rm = rm = for_build(self.geometry, taps, windows)
        self.addr_bytes = rm.addr_bytes
        self._by_offset = {r.offset: r for r in rm.registers}
        self._ctrl, self._status, self._errors = rm["CTRL"], rm["STATUS"], rm["ERRORS"]
        self.soft_reset()

    # ---- state ------------------------------------------------------------------------------------------
    def soft_reset(self) -> None:
        """Power-on / CTRL.SOFT_RESET state.  The results buffer's memory is not reset: its content is unknown
        until a frame commits."""
        self.fields: dict[tuple[str, str], int] = {}
        for r in self.rm.registers:
            for f in r.fields:
                if f.access in (Access.RW, Access.W1C):
                    self.fields[(r.name, f.name)] = f.reset or 0
        self.busy = False
        self.pipe_bad_config = False
        self.frame_dropped = False
        self.committed: tuple | None = None  # the last committed frame's positions, one per window on
        self.frame_count = 0
        self.expected_words = 0
        self.words: list[int] = []
        self.frame_cfg: Config | None = None
        self.frame_shape = (0, 0)
        self.frame_windows: tuple[spec.Window, ...] = ()
        # per (window, axis): frame column/row -> position.  The results buffer has two banks and a commit
        # writes the back one, then swaps: a column outside this frame's window reads what the frame two
        # commits ago left in the bank now in front (or the unknown power-on content).
        self.results: dict[tuple[int, str], dict[int, int]] | None = None
        self.back_results: dict[tuple[int, str], dict[int, int]] | None = None

    def get(self, reg: str, fld: str = "VALUE") -> int:
        return self.fields[(reg, fld)]

    def _set_error(self, name: str) -> None:
        self.fields[("ERRORS", name)] = 1

    @property
    def errors(self) -> set[str]:
        return {f.name for f in self._errors.fields if self.fields[("ERRORS", f.name)]}

    @property
    def done(self) -> bool:
        return bool(self.get("STATUS", "DONE"))

    def status_value(self) -> int:
        err = bool(self.errors)
        irq = bool(self.get("CTRL", "IRQ_EN")) and (self.done or err)
        bits = {"BUSY": self.busy, "DONE": self.done, "ERROR": err, "IRQ": irq}
        return sum(int(bits[f.name]) << f.lsb for f in self._status.fields)

    def errors_value(self) -> int:
        return sum(self.fields[("ERRORS", f.name)] << f.lsb for f in self._errors.fields)

    def windows(self) -> tuple[spec.Window, ...]:
        """WIN0.. as the registers hold them (X1 = 0, Y1 = 0: the frame's edge)."""
        return tuple(spec.Window(self.get(f"WIN{n}_X", "X0"), self.get(f"WIN{n}_Y", "Y0"),
                                 self.get(f"WIN{n}_X", "X1") or self.get("FRAME_WIDTH"),
                                 self.get(f"WIN{n}_Y", "Y1") or self.get("FRAME_HEIGHT"),
                                 self.get(f"WIN{n}_AXIS", "AXIS"))
                     for n in range(self.n_windows))

    def config(self) -> Config | None:
        """The registers as a :class:`plazer.model.Config` (None when they hold no valid configuration)."""
        half = self.taps // 2
        coefs = [self.get(f"COEF{d}") for d in range(half + 1)]
        kernel = coefs[:0:-1] + coefs
        try:
            return Config(threshold=self.get("THRESHOLD"), min_weight=self.get("MIN_WEIGHT"),
                          channel_weights=tuple(self.get("CHANNEL_WEIGHTS", c) for c in "RGB"),
                          kernel=tuple(kernel), shift=self.get("COEF_SHIFT"),
                          weight_mode=self.get("CTRL", "WEIGHT_MODE"),
                          segment_mode=self.get("CTRL", "SEGMENT_MODE"))
        except ConfigError:
            return None

    def cfg_ok(self) -> bool:
        w, h = self.get("FRAME_WIDTH"), self.get("FRAME_HEIGHT")
        return 1 <= w <= self.max_width and 1 <= h <= self.max_height

    @property
    def words_left(self) -> int:
        return self.expected_words - len(self.words) if self.busy else 0

    # ---- bus ----------------------------------------------------------------------------------------------
    def mapped_register(self, addr: int) -> Register | None:
        return self._by_offset.get(addr)

    def _area_of(self, addr: int) -> tuple[object, int] | None:
        for a in self.rm.areas:
            if a.offset <= addr < a.offset + a.size:
                return a, (addr - a.offset) // 4
        return None

    def is_unmapped(self, addr: int) -> bool:
        if addr in self._by_offset:
            return False
        hit = self._area_of(addr)
        return hit is None or hit[1] >= hit[0].words

    def write(self, addr: int, value: int) -> None:
        """One bus write of a whole word."""
        value &= 0xFFFFFFFF
        r = self._by_offset.get(addr)
        if r is None:
            if self.is_unmapped(addr):
                self._set_error("UNMAPPED")
            return  # window words are read-only: the write is accepted and ignored
        if r.name == "PIXEL":
            self._pixel(value)
            return
        if r.checked and not r.accepts(value):
            self._set_error("BAD_VALUE")  # refused whole: no field stored, no strobe
            return
        strobes = {f.name for f in r.fields if f.access is Access.PULSE and value & f.mask}
        busy_at_write = self.busy
        for f in r.fields:
            v = (value & f.mask) >> f.lsb
            key = (r.name, f.name)
            if f.access is Access.RW:
                if f.locked and busy_at_write and v != self.fields[key]:
                    self._set_error("BUSY_WRITE")
                else:
                    self.fields[key] = v
            elif f.access is Access.W1C and v:
                self.fields[key] = 0
                if key == ("ERRORS", "FRAMING"):
                    self.pipe_bad_config = False  # clearing ERRORS.FRAMING clears the pipeline's flags
        if r is self._ctrl:
            self._strobes(strobes)

    def _strobes(self, strobes: set[str]) -> None:
        if "SOFT_RESET" in strobes:
            self.soft_reset()
            return
        if "START" in strobes:
            if self.busy:
                self._set_error("START_BUSY")
            elif not self.cfg_ok():
                self._set_error("BAD_CONFIG")
            else:
                self.busy = True
                self.fields[("STATUS", "DONE")] = 0
                w, h = self.get("FRAME_WIDTH"), self.get("FRAME_HEIGHT")
                self.frame_shape = (w, h)
                self.expected_words = pixel_words(w, h)
                self.words = []
                self.frame_cfg = self.config()
                self.frame_windows = self.windows()
                return  # START and ABORT together are not a sequence the model describes
        if "ABORT" in strobes:
            self.busy = False
            self.words = []
            self.expected_words = 0

    def windows_ok(self) -> bool:
        """The pipeline's rule at a frame's first pixel: a window on, every window on inside the frame."""
        w, h = self.frame_shape
        on = [win for win in self.frame_windows if win.on]
        return bool(on) and all(0 <= v.x0 < v.x1 <= w and 0 <= v.y0 < v.y1 <= h for v in on)

    def _pixel(self, word: int) -> None:
        if not self.busy or len(self.words) >= self.expected_words:
            self._set_error("PIXEL_IDLE")
            return
        if not self.words:
            self.frame_dropped = not self.windows_ok()
            if self.frame_dropped:
                self._set_error("FRAMING")
                self.pipe_bad_config = True
        self.words.append(word)
        if len(self.words) == self.expected_words:
            self._commit()

    def _commit(self) -> None:
        w, h = self.frame_shape
        raw = np.array(self.words, dtype="<u4").view(np.uint8)[:3 * w * h]
        frame = raw.reshape(h, w, 3)
        if self.frame_dropped:
            return  # the pipeline dropped it at its first pixel: no DONE ever comes, BUSY stays until ABORT
        got = process_windows(frame, self.frame_cfg, self.frame_windows, geometry=self.geometry)
        self.committed = got
        self.busy = False
        results = dict(self.back_results or {})
        on = [n for n, win in enumerate(self.frame_windows) if win.on]
        for n, p in zip(on, got, strict=True):
            win = self.frame_windows[n]
            if win.has_cols:
                results[(n, "COLS")] = {**results.get((n, "COLS"), {}),
                                        **{win.x0 + i: int(v) for i, v in enumerate(p.columns)}}
            if win.has_rows:
                results[(n, "ROWS")] = {**results.get((n, "ROWS"), {}),
                                        **{win.y0 + i: int(v) for i, v in enumerate(p.rows)}}
        self.back_results, self.results = self.results, results
        self.words = []
        self.expected_words = 0
        self.fields[("STATUS", "DONE")] = 1
        self.frame_count = (self.frame_count + 1) & 0xFFFFFFFF

    def read(self, addr: int) -> Read:
        """One bus read; unmapped reads raise ERRORS.UNMAPPED as the hardware does."""
        if self.is_unmapped(addr):
            self._set_error("UNMAPPED")
            return Read(UNMAPPED_VALUE, unmapped=True)
        r = self._by_offset.get(addr)
        if r is None:
            area, word = self._area_of(addr)
            pos = (self.results or {}).get((area.window, area.axis), {})
            lo, hi = pos.get(2 * word, UNKNOWN), pos.get(2 * word + 1, UNKNOWN)
            if lo is UNKNOWN or hi is UNKNOWN:
                return Read(UNKNOWN)  # no frame gave that column or row: whatever the memory held
            return Read(lo | hi << 16)
        return Read(self.register_value(r))

    def register_value(self, r: Register) -> int | None:
        if r.name in _LIVE:
            return UNKNOWN
        if r.name == "STATUS":
            return self.status_value()
        if r.name == "ERRORS":
            return self.errors_value()
        if r.name == "FRAME_COUNT":
            return self.frame_count
        if r.name == "FIFO_LEVEL":
            return 0  # the SoC is compared only when quiet: the pipeline has taken every word pushed
        if r.name == "PIPE_ERRORS":
            # the SoC frames the stream itself: only windows outside the frame make a framing error
            return self.rm.pipe_errors.bad_config.mask if self.pipe_bad_config else 0
        v = 0
        for f in r.fields:
            v |= self._field_read(r, f) << f.lsb
        return v

    def _field_read(self, r: Register, f: Field) -> int:
        if f.access in (Access.PULSE, Access.WO):
            return 0
        if (r.name, f.name) in self.fields:
            return self.fields[(r.name, f.name)]
        if f.reset is not None:
            return f.reset
        hw = {("CAPS", "MAX_WIDTH"): self.max_width, ("CAPS", "MAX_HEIGHT"): self.max_height,
              ("PIPE_CAPS", "TAPS"): self.taps, ("PIPE_CAPS", "WINDOWS"): self.n_windows,
              ("PIPE_CAPS", "POS_FRAC_BITS"): self.geometry.pos_frac_bits, ("FIFO_DEPTH", "VALUE"): self.fifo_depth,
              ("PIPE_CAPS", "CAMERA"): int(self.rm.build.camera),
              ("PIPE_CAPS", "BACKGROUND"): int(self.rm.build.background),
              ("PIPE_CAPS", "PACKETS"): int(self.rm.build.packets)}
        if (r.name, f.name) not in hw:
            raise KeyError(f"the register model does not know {r.name}.{f.name}")
        return hw[(r.name, f.name)]
