"""The typed host accessors (plazer.regs): the bus transactions they make and the values they decode."""

from __future__ import annotations

import pytest

from plazer import spec
from plazer.errors import ConfigError
from plazer.regmap import REGMAP
from plazer.regs import Registers, RegisterValue


class LogBus:
    """A bus that is plain memory and records every access (so a test sees each transaction)."""

    def __init__(self) -> None:
        self.mem: dict[int, int] = {}
        self.log: list[tuple] = []

    def read32(self, addr: int) -> int:
        self.log.append(("r", addr))
        return self.mem.get(addr, 0)

    def write32(self, addr: int, value: int) -> None:
        self.log.append(("w", addr, value))
        self.mem[addr] = value


def test_raw_and_field_writes_make_one_transaction_each() -> None:
    bus = LogBus()
    regs = Registers(bus)
    regs.threshold.write(80)
    regs.ctrl.write(start=1, weight_mode=spec.WeightMode.BINARY)
    ctrl = REGMAP.ctrl
    assert bus.log == [("w", REGMAP.threshold.offset, 80),
                       ("w", ctrl.offset, ctrl.start.mask | ctrl.weight_mode.mask)]
    assert regs.threshold.read() == 80  # a register that is only its value reads as an int
    regs.ctrl.write(segment_mode="strongest")  # enum members by name, too
    assert regs.ctrl.read().segment_mode is spec.SegmentMode.STRONGEST


def test_keyword_values_that_do_not_fit_are_refused_before_the_bus() -> None:
    bus = LogBus()
    regs = Registers(bus)
    for call in (lambda: regs.channel_weights.write(r=spec.CHANNEL_WEIGHT_MAX + 1),
                 lambda: regs.ctrl.write(weight_mode=2),
                 lambda: regs.ctrl.write(weight_mode="grey"),
                 lambda: regs.ctrl.write(no_such_field=1),
                 lambda: regs.caps.write(taps=3),  # read-only
                 lambda: regs.threshold.write(5, value=5)):
        with pytest.raises(ConfigError):
            call()
    assert bus.log == []
    regs.threshold.write(300)  # a raw word goes as given: the device refuses it (ERRORS.BAD_VALUE)
    regs.threshold.write(value=7)  # the field by its name
    assert bus.log == [("w", REGMAP.threshold.offset, 300), ("w", REGMAP.threshold.offset, 7)]
    with pytest.raises(ConfigError):
        regs.threshold.write(value=300)


def test_modify_keeps_stored_fields_and_never_strobes_or_clears() -> None:
    bus = LogBus()
    regs = Registers(bus)
    ctrl = REGMAP.ctrl
    bus.mem[ctrl.offset] = ctrl.start.mask | ctrl.segment_mode.mask  # a stray strobe bit read back
    regs.ctrl.modify(irq_en=1)
    assert bus.mem[ctrl.offset] == ctrl.segment_mode.mask | ctrl.irq_en.mask
    regs.ctrl.irq_en.write(0)
    assert bus.mem[ctrl.offset] == ctrl.segment_mode.mask
    errs = REGMAP.errors
    bus.mem[errs.offset] = errs.fifo_overflow.mask | errs.bad_value.mask
    regs.errors.fifo_overflow.clear()
    assert bus.log[-1] == ("w", errs.offset, errs.fifo_overflow.mask)  # W1C: exactly its bit


def test_decoded_values_name_their_fields() -> None:
    bus = LogBus()
    regs = Registers(bus)
    errs = REGMAP.errors
    bus.mem[errs.offset] = errs.fifo_overflow.mask | errs.bad_value.mask
    v = regs.errors.read()
    assert isinstance(v, RegisterValue) and int(v) == bus.mem[errs.offset]
    assert v.fifo_overflow == 1 and v.unmapped == 0 and v.flags() == {"FIFO_OVERFLOW", "BAD_VALUE"}
    assert regs.errors.fifo_overflow.read() == 1
    assert "fifo_overflow=1" in repr(v)
    with pytest.raises(AttributeError):
        _ = v.no_such_field
    caps = REGMAP.caps
    bus.mem[caps.offset] = 640 << caps.max_width.lsb | 480 << caps.max_height.lsb
    assert regs.caps.read().as_dict() == {"MAX_WIDTH": 640, "MAX_HEIGHT": 480}
    pipe = REGMAP.pipe_caps
    bus.mem[pipe.offset] = 15 << pipe.taps.lsb | 2 << pipe.windows.lsb | 6 << pipe.pos_frac_bits.lsb
    assert regs.pipe_caps.read().as_dict() == {"TAPS": 15, "WINDOWS": 2, "POS_FRAC_BITS": 6, "CAMERA": 0,
                                               "BACKGROUND": 0, "PACKETS": 0}


def test_lookup_by_name_windows_and_dump() -> None:
    bus = LogBus()
    regs = Registers(bus)
    assert regs["threshold"] is regs.threshold is regs["THRESHOLD"]
    with pytest.raises(KeyError):
        regs["NOPE"]
    bus.mem[REGMAP.win0_cols.offset + 4] = 7
    assert regs.win0_cols.read(2) == [0, 7]
    assert regs.win0_cols.read(1, start=1) == [7]
    assert regs.area(0, "COLS") is regs.win0_cols
    bus.mem[REGMAP.win1_rows.offset + 8] = 9
    assert regs.area(1, "ROWS").read(1, start=2) == [9]
    with pytest.raises(ConfigError):
        regs.win0_cols.read(REGMAP.win0_cols.words + 1)
    bus.log.clear()
    d = regs.dump()
    assert list(d) == [r.name for r in REGMAP if r.readable] and "PIXEL" not in d
    assert all(op == "r" for op, *_ in bus.log)  # a dump only reads
