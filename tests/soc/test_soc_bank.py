"""CSR bank and bus decoder, elaborated from the register map: every access type, resets, holes, back-to-back."""

from __future__ import annotations

import random

import pytest
from amaranth.sim import Simulator
from plazer.gateware.bus import Decoder
from plazer.gateware.csr import CSRBank, capabilities
from plazer.sim import busmaster as wb
from regwords import sample_words

from plazer import spec
from plazer.regmap import REGMAP, UNMAPPED_VALUE, Access

#: the bank's two bus timings: answered in the clock presented, or decoded in a clock of its own
BOTH_TIMINGS = pytest.mark.parametrize("registered", [False, True], ids=["same-clock", "registered"])


def run(dut: object, bench: object, clock: bool = True) -> None:
    sim = Simulator(dut)
    if clock:
        sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()


def _readable(r: object) -> bool:
    return any(f.access not in (Access.PULSE, Access.WO) for f in r.fields)


@BOTH_TIMINGS
def test_reset_values_of_every_register(registered: bool) -> None:
    bank = CSRBank(registered=registered)

    async def bench(ctx: object) -> None:
        for r in REGMAP.registers:
            data, err = await wb.read(ctx, bank.bus, r.offset)
            assert not err
            # hardware-driven fields are inputs left at 0 here, but for the build's capabilities
            expect = r.reset | sum(v << f.lsb for f, v in capabilities(REGMAP).items() if f.register is r)
            assert data == expect, f"{r.name}: {data:#x} != {expect:#x}"

    run(bank, bench)


def _largest(r: object) -> int:
    """Every writable field at the largest value it accepts (every bit set where the width is the limit)."""
    return sum(f.limit << f.lsb for f in r.fields if f.access is not Access.RO)


@BOTH_TIMINGS
def test_rw_fields_store_their_largest_values_and_ro_ignore_writes(registered: bool) -> None:
    bank = CSRBank(registered=registered)

    async def bench(ctx: object) -> None:
        for r in REGMAP.registers:
            if not _readable(r) or r.refuses:
                continue
            before, _ = await wb.read(ctx, bank.bus, r.offset)
            big = 0xFFFFFFFF if not r.checked else _largest(r) & ~sum(f.mask for f in r.fields
                                                                        if f.access is Access.PULSE)
            assert r.accepts(big)
            assert not await wb.write(ctx, bank.bus, r.offset, big)
            after, _ = await wb.read(ctx, bank.bus, r.offset)
            rw = sum(f.mask for f in r.fields if f.access is Access.RW)
            w1c = sum(f.mask for f in r.fields if f.access is Access.W1C)
            assert after == (before & ~rw & ~w1c) | (big & rw), r.name  # RW stored; RO unchanged; W1C cleared
            assert not ctx.get(bank.bad_value), r.name
            assert not await wb.write(ctx, bank.bus, r.offset, 0)
            after, _ = await wb.read(ctx, bank.bus, r.offset)
            assert after & rw == 0, r.name

    run(bank, bench)


def test_windows_and_camera_registers_the_build_lacks_read_zero_and_refuse_every_write() -> None:
    bank = CSRBank()
    absent = [r for r in REGMAP.registers if r.refuses]
    camera = ["CAMERA_CTRL", "CAMERA_STATUS", "CAMERA_SIZE", "CAMERA_PERIOD", "CAMERA_FRAMES", "CAMERA_DROPPED",
              "SCCB_DEVICE", "SCCB_CMD", "SCCB_STATUS"]
    assert [r.name for r in absent] == camera + [f"WIN{n}_{k}" for n in range(spec.DEFAULT_WINDOWS, spec.MAX_WINDOWS)
                                                 for k in ("X", "Y", "AXIS")]

    async def bench(ctx: object) -> None:
        for r in absent:
            for value in (0, 1, 0xFFFFFFFF, 5 << 16):
                assert not r.accepts(value)
                ctx.set(bank.bus.cyc, 1)
                ctx.set(bank.bus.stb, 1)
                ctx.set(bank.bus.we, 1)
                ctx.set(bank.bus.adr, r.offset >> 2)
                ctx.set(bank.bus.dat_w, value)
                assert ctx.get(bank.bus.ack) and not ctx.get(bank.bus.err)  # acknowledged, never a fault
                await ctx.tick()
                wb.idle(ctx, bank.bus)
                assert ctx.get(bank.bad_value), (r.name, value)  # even 0: the build has no such window
                await ctx.tick()
                data, err = await wb.read(ctx, bank.bus, r.offset)
                assert not err and data == 0, r.name

    run(bank, bench)


def test_values_that_do_not_fit_are_refused_whole_and_flagged() -> None:
    """THRESHOLD 300 is not cut to 44, a channel weight above 256 is not stored, a stray bit in CTRL does not
    start a frame: the old value stays and ``bad_value`` pulses (the SoC makes it ERRORS.BAD_VALUE)."""
    bank = CSRBank()
    thr, cw, ctrl = REGMAP.threshold, REGMAP.channel_weights, REGMAP.ctrl

    async def bench(ctx: object) -> None:
        strobes = []

        async def refused(reg: object, value: int) -> int:
            assert not reg.accepts(value)
            before, _ = await wb.read(ctx, bank.bus, reg.offset)
            ctx.set(bank.bus.cyc, 1)
            ctx.set(bank.bus.stb, 1)
            ctx.set(bank.bus.we, 1)
            ctx.set(bank.bus.adr, reg.offset >> 2)
            ctx.set(bank.bus.dat_w, value)
            assert ctx.get(bank.bus.ack) and not ctx.get(bank.bus.err)  # the bus does not hang or fault
            strobes.append(ctx.get(bank.ctrl.start.strobe))
            await ctx.tick()
            wb.idle(ctx, bank.bus)
            assert ctx.get(bank.bad_value)
            await ctx.tick()
            assert not ctx.get(bank.bad_value)  # one pulse per refused write
            after, _ = await wb.read(ctx, bank.bus, reg.offset)
            assert after == before, f"{reg.name}: {before:#x} became {after:#x}"
            return after

        await wb.write(ctx, bank.bus, thr.offset, 80)
        assert await refused(thr, 300) == 80
        await refused(cw, (spec.CHANNEL_WEIGHT_MAX + 1) << cw.g.lsb)
        await refused(ctrl, ctrl.start.mask | 1 << 5)
        assert strobes == [0, 0, 0]
        # What fits is taken, with no flag: the limits are inclusive.
        await wb.write(ctx, bank.bus, thr.offset, thr.value.max)
        assert not ctx.get(bank.bad_value)
        assert (await wb.read(ctx, bank.bus, thr.offset))[0] == thr.value.max

    run(bank, bench)


def test_w1c_set_clear_and_set_wins_over_clear() -> None:
    bank = CSRBank()
    reg = REGMAP.errors
    f = reg.fifo_overflow
    port = bank.errors.fifo_overflow

    async def bench(ctx: object) -> None:
        ctx.set(port.set, 1)
        await ctx.tick()
        ctx.set(port.set, 0)
        v, _ = await wb.read(ctx, bank.bus, reg.offset)
        assert v == f.mask
        await wb.write(ctx, bank.bus, reg.offset, ~f.mask)  # writing 0 to it: no effect
        v, _ = await wb.read(ctx, bank.bus, reg.offset)
        assert v == f.mask
        # A hardware set in the very cycle of the clearing write wins: no event is lost.
        ctx.set(port.set, 1)
        await wb.write(ctx, bank.bus, reg.offset, f.mask)
        ctx.set(port.set, 0)
        v, _ = await wb.read(ctx, bank.bus, reg.offset)
        assert v == f.mask
        await wb.write(ctx, bank.bus, reg.offset, f.mask)
        v, _ = await wb.read(ctx, bank.bus, reg.offset)
        assert v == 0
        # The hardware clear input clears too.
        ctx.set(port.set, 1)
        await ctx.tick()
        ctx.set(port.set, 0)
        ctx.set(port.clr, 1)
        await ctx.tick()
        ctx.set(port.clr, 0)
        v, _ = await wb.read(ctx, bank.bus, reg.offset)
        assert v == 0

    run(bank, bench)


def test_pulse_fields_strobe_one_cycle_and_read_zero() -> None:
    bank = CSRBank()
    ctrl = REGMAP.ctrl

    async def bench(ctx: object) -> None:
        seen = []
        ctx.set(bank.bus.cyc, 1)
        ctx.set(bank.bus.stb, 1)
        ctx.set(bank.bus.we, 1)
        ctx.set(bank.bus.adr, ctrl.offset >> 2)
        ctx.set(bank.bus.dat_w, ctrl.start.mask | ctrl.irq_en.mask)
        seen.append((ctx.get(bank.ctrl.start.strobe), ctx.get(bank.ctrl.abort.strobe), ctx.get(bank.bus.ack)))
        await ctx.tick()
        wb.idle(ctx, bank.bus)
        for _ in range(3):
            seen.append((ctx.get(bank.ctrl.start.strobe), ctx.get(bank.ctrl.abort.strobe), ctx.get(bank.bus.ack)))
            await ctx.tick()
        assert seen == [(0, 0, 1), (1, 0, 0), (0, 0, 0), (0, 0, 0)]  # acknowledged at once, acting a clock later
        v, _ = await wb.read(ctx, bank.bus, ctrl.offset)
        assert v & ctrl.start.mask == 0 and v & ctrl.irq_en.mask

    run(bank, bench)


def test_wo_port_strobes_each_word_back_to_back() -> None:
    bank = CSRBank()
    addr = REGMAP.pixel.offset

    async def bench(ctx: object) -> None:
        got = []

        async def burst() -> None:
            await wb.write_burst(ctx, bank.bus, addr, [10, 11, 12, 13])

        # Collect the write strobes cycle by cycle while the master holds stb high.
        ctx.set(bank.bus.cyc, 1)
        ctx.set(bank.bus.stb, 1)
        ctx.set(bank.bus.we, 1)
        ctx.set(bank.bus.adr, addr >> 2)
        for v in [10, 11, 12, 13]:
            ctx.set(bank.bus.dat_w, v)
            assert ctx.get(bank.bus.ack)
            if ctx.get(bank.pixel.strobe):
                got.append(ctx.get(bank.pixel.data))
            await ctx.tick()
        wb.idle(ctx, bank.bus)
        if ctx.get(bank.pixel.strobe):  # each word strobes a clock after its write
            got.append(ctx.get(bank.pixel.data))
        assert got == [10, 11, 12, 13]
        v, _ = await wb.read(ctx, bank.bus, addr)
        assert v == 0

    run(bank, bench)


def test_locked_fields_refuse_changes_while_busy() -> None:
    bank = CSRBank()
    thr = REGMAP.threshold
    ctrl = REGMAP.ctrl

    async def bench(ctx: object) -> None:
        await wb.write(ctx, bank.bus, thr.offset, 100)
        await ctx.tick()  # a write acts (and meets the lock) a clock after its bus cycle
        ctx.set(bank.busy, 1)
        flags = []
        ctx.set(bank.bus.cyc, 1)
        ctx.set(bank.bus.stb, 1)
        ctx.set(bank.bus.we, 1)
        ctx.set(bank.bus.adr, thr.offset >> 2)
        for v in (100, 7):  # same value: no complaint; a change: refused and flagged (two clocks later)
            ctx.set(bank.bus.dat_w, v)
            await ctx.tick()
            flags.append(ctx.get(bank.busy_write))
        wb.idle(ctx, bank.bus)
        for _ in range(2):
            await ctx.tick()
            flags.append(ctx.get(bank.busy_write))
        assert flags == [0, 0, 1, 0]
        v, _ = await wb.read(ctx, bank.bus, thr.offset)
        assert v == 100
        # CTRL while busy: IRQ_EN and the strobes still act, the locked mode bits do not change.
        old, _ = await wb.read(ctx, bank.bus, ctrl.offset)
        await wb.write(ctx, bank.bus, ctrl.offset, ctrl.irq_en.mask)
        v, _ = await wb.read(ctx, bank.bus, ctrl.offset)
        assert v == old | ctrl.irq_en.mask
        ctx.set(bank.busy, 0)
        await wb.write(ctx, bank.bus, thr.offset, 7)
        v, _ = await wb.read(ctx, bank.bus, thr.offset)
        assert v == 7

    run(bank, bench)


def test_holes_terminate_with_err_and_defined_value() -> None:
    bank = CSRBank()
    used = {r.offset for r in REGMAP.registers}
    holes = [a for a in range(0, 0x800, 4) if a not in used]

    async def bench(ctx: object) -> None:
        for a in holes[::7] + [holes[-1]]:
            ctx.set(bank.bus.cyc, 1)
            ctx.set(bank.bus.stb, 1)
            ctx.set(bank.bus.we, 0)
            ctx.set(bank.bus.adr, a >> 2)
            assert ctx.get(bank.bus.err) and not ctx.get(bank.bus.ack)
            assert ctx.get(bank.bus.dat_r) == UNMAPPED_VALUE
            await ctx.tick()
            wb.idle(ctx, bank.bus)
            assert ctx.get(bank.unmapped)  # a clock after the access
            assert await wb.write(ctx, bank.bus, a, 0x1234) == 1

    run(bank, bench)


@BOTH_TIMINGS
def test_back_to_back_mixed_transactions(registered: bool) -> None:
    bank = CSRBank(registered=registered)
    a, b = REGMAP.threshold.offset, REGMAP.min_weight.offset

    async def bench(ctx: object) -> None:
        for i in range(20):
            await wb.write(ctx, bank.bus, a, i, keep=True)
            await wb.write(ctx, bank.bus, b, 1000 + i, keep=True)
            va, _ = await wb.read(ctx, bank.bus, a, keep=True)
            vb, _ = await wb.read(ctx, bank.bus, b, keep=True)
            assert (va, vb) == (i, 1000 + i)
        wb.idle(ctx, bank.bus)

    run(bank, bench)


def test_decoder_routes_and_flags_unmapped() -> None:
    dec = Decoder(11, [("a", 0, 512), ("b", 0x200, 512), ("c", 0x400, 256)])

    async def bench(ctx: object) -> None:
        for sub in (dec.a, dec.b, dec.c):
            ctx.set(sub.dat_r, id(sub) & 0xFFFF)
        for word, target in ((0, dec.a), (0x1FF, dec.a), (0x200, dec.b), (0x45F, dec.c), (0x4FF, dec.c)):
            ctx.set(dec.bus.cyc, 1)
            ctx.set(dec.bus.stb, 1)
            ctx.set(dec.bus.adr, word)
            for sub in (dec.a, dec.b, dec.c):  # a subordinate answers only an access it is selected for
                ctx.set(sub.ack, ctx.get(sub.stb))
            assert ctx.get(target.stb) and ctx.get(dec.bus.ack) and not ctx.get(dec.unmapped)
            assert ctx.get(dec.bus.dat_r) == id(target) & 0xFFFF
            assert sum(ctx.get(s.stb) for s in (dec.a, dec.b, dec.c)) == 1
        for word in (0x500, 0x6AB, 0x7FF):
            ctx.set(dec.bus.adr, word)
            for sub in (dec.a, dec.b, dec.c):
                ctx.set(sub.ack, ctx.get(sub.stb))
            assert ctx.get(dec.unmapped) and ctx.get(dec.bus.err) and not ctx.get(dec.bus.ack)
            assert ctx.get(dec.bus.dat_r) == UNMAPPED_VALUE
            assert not any(ctx.get(s.stb) for s in (dec.a, dec.b, dec.c))

    run(dec, bench, clock=False)


@BOTH_TIMINGS
def test_bank_refuses_exactly_what_the_map_refuses(registered: bool) -> None:
    """The bank's hardware check is ``Register.accepts`` (which the C header's plazer_write_accepted mirrors):
    random words, words made of in-range fields and words made of in-width fields, on every checked register."""
    rng = random.Random(5)
    cases = []
    for r in REGMAP:
        if not r.checked:
            continue
        pulses = sum(f.mask for f in r.fields if f.access is Access.PULSE)
        cases += [(r, v & ~pulses) for v in sample_words(r, rng, 12)]
    assert any(r.accepts(v) for r, v in cases) and any(not r.accepts(v) for r, v in cases)
    bank = CSRBank(registered=registered)

    async def bench(ctx: object) -> None:
        for r, v in cases:
            before, _ = await wb.read(ctx, bank.bus, r.offset)
            await wb.write(ctx, bank.bus, r.offset, v)
            assert ctx.get(bank.bad_value) == (not r.accepts(v)), f"{r.name} {v:#x}"
            after, _ = await wb.read(ctx, bank.bus, r.offset)
            rw = sum(f.mask for f in r.fields if f.access is Access.RW)
            assert after & rw == ((v if r.accepts(v) else before) & rw), f"{r.name} {v:#x}"

    run(bank, bench)


def test_registered_bank_answers_a_clock_later_and_acts_as_the_same_clock_bank() -> None:
    """A registered bank: a write is answered a clock after it is presented (so a held ``stb`` writes a word
    every two clocks) and acts a clock after its answer; a hole's ``err`` and ``unmapped`` come a clock
    later too; a read still takes three wait states."""
    bank = CSRBank(registered=True)
    pixel, thr = REGMAP.pixel.offset, REGMAP.threshold.offset
    used = {r.offset for r in REGMAP.registers}
    hole = next(a for a in range(0, 0x800, 4) if a not in used)

    async def bench(ctx: object) -> None:
        bus = bank.bus
        ctx.set(bus.cyc, 1)
        ctx.set(bus.stb, 1)
        ctx.set(bus.we, 1)
        ctx.set(bus.adr, pixel >> 2)
        seen = []  # (ack, strobe, data) per clock while four words go in with stb held
        words = iter([10, 11, 12, 13])
        ctx.set(bus.dat_w, next(words))
        for _ in range(9):
            ack = ctx.get(bus.ack)
            seen.append((ack, ctx.get(bank.pixel.strobe), ctx.get(bank.pixel.data)))
            await ctx.tick()
            if ack:
                word = next(words, None)
                if word is None:
                    wb.idle(ctx, bus)
                else:
                    ctx.set(bus.dat_w, word)
        assert [a for a, _, _ in seen] == [0, 1] * 4 + [0]
        assert [d for _, st, d in seen if st] == [10, 11, 12, 13]
        assert [st for _, st, _ in seen] == [0, 0] + [1, 0] * 3 + [1]  # each a clock after its answer

        ctx.set(bus.cyc, 1)
        ctx.set(bus.stb, 1)
        ctx.set(bus.we, 0)
        ctx.set(bus.adr, hole >> 2)
        answers = []
        for _ in range(3):
            answers.append((ctx.get(bus.ack), ctx.get(bus.err), ctx.get(bank.unmapped)))
            await ctx.tick()
            if answers[-1][1]:
                wb.idle(ctx, bus)
        assert answers == [(0, 0, 0), (0, 1, 0), (0, 0, 1)]

        assert await wb.write(ctx, bus, thr, 77) == 0
        ctx.set(bus.cyc, 1)
        ctx.set(bus.stb, 1)
        ctx.set(bus.we, 0)
        ctx.set(bus.adr, thr >> 2)
        clocks = 0
        while not ctx.get(bus.ack):
            clocks += 1
            await ctx.tick()
        assert (clocks, ctx.get(bus.dat_r)) == (3, 77)
        await ctx.tick()
        wb.idle(ctx, bus)

    run(bank, bench)


# ---- the same rules on the whole SoC, over its bus ---------------------------------------------------------------
def _soc_device() -> object:
    from plazer.sim.amaranth_soc import AmaranthTransport

    from plazer.device import Device

    return Device(AmaranthTransport(taps=5, max_width=24, max_height=16, fifo_depth=16))


def test_soc_refuses_values_that_do_not_fit_and_flags_bad_value() -> None:
    dev = _soc_device()
    regs = dev.regs
    try:
        regs.threshold.write(80)
        assert regs.errors.read().flags() == set()
        regs.threshold.write(300)  # 0x12C: not cut to 44
        assert regs.threshold.read() == 80
        assert regs.errors.read().flags() == {"BAD_VALUE"} and regs.status.read().error
        regs.errors.bad_value.clear()
        assert regs.errors.read().flags() == set()
        regs.channel_weights.write(r=256, g=0, b=0)
        regs.channel_weights.write(REGMAP.channel_weights.g.mask)  # G = 511 > 256
        assert regs.channel_weights.read().as_dict() == {"R": 256, "G": 0, "B": 0}
        assert regs.errors.bad_value.read() == 1
        regs.errors.clear_all()
        # A CTRL write with a stray bit is refused whole: no START, no mode change.
        regs.frame_width.write(4)
        regs.frame_height.write(4)
        regs.ctrl.write(REGMAP.ctrl.start.mask | REGMAP.ctrl.weight_mode.mask | 1 << 30)
        st = regs.status.read()
        assert not st.busy and regs.ctrl.read().weight_mode is spec.WeightMode.SUBPIXEL
        assert regs.errors.read().flags() == {"BAD_VALUE"}
    finally:
        dev.t.close()


def test_soc_start_refuses_a_frame_larger_than_the_build() -> None:
    """FRAME_WIDTH 4736 is stored as written (not cut to 640 or to the build's 24), and START refuses it."""
    dev = _soc_device()
    regs = dev.regs
    try:
        info = dev.probe()
        for w, h in ((4736, 4), (4, 4736), (info.max_width + 1, 1), (1, info.max_height + 1)):
            regs.errors.clear_all()
            regs.frame_width.write(w)
            regs.frame_height.write(h)
            assert (regs.frame_width.read(), regs.frame_height.read()) == (w, h)
            assert regs.errors.read().flags() == set()
            regs.ctrl.write(start=1)
            assert not regs.status.busy.read()
            assert regs.errors.read().flags() == {"BAD_CONFIG"}
        # A width no field can hold is refused at the write and the old width stays.
        regs.errors.clear_all()
        regs.frame_width.write(1 << REGMAP.frame_width.value.width)
        assert regs.frame_width.read() == 1 and regs.errors.read().flags() == {"BAD_VALUE"}
        # The largest frame of the build is taken.
        regs.errors.clear_all()
        regs.frame_width.write(info.max_width)
        regs.frame_height.write(info.max_height)
        regs.ctrl.write(start=1)
        assert regs.status.busy.read() and regs.errors.read().flags() == set()
        regs.ctrl.write(abort=1)
    finally:
        dev.t.close()


@BOTH_TIMINGS
def test_register_slice_passes_every_access_and_answer_once(registered: bool) -> None:
    """The bank behind a register slice: back-to-back reads and writes, a refused value and a hole answer as
    they do directly, each exactly once, two clocks later."""
    from amaranth import Module
    from amaranth.lib import wiring
    from plazer.gateware.bus import RegisterSlice

    bank = CSRBank(registered=registered)
    top = Module()
    top.submodules.bank = bank
    top.submodules.slice = sl = RegisterSlice(len(bank.bus.adr))
    wiring.connect(top, sl.o, bank.bus)
    a, b = REGMAP.threshold.offset, REGMAP.min_weight.offset
    hole = next(x for x in range(0, 0x800, 4) if all(r.offset != x for r in REGMAP.registers))

    async def bench(ctx: object) -> None:
        rng = random.Random(3)
        expect = {a: REGMAP.threshold.reset, b: REGMAP.min_weight.reset}
        for _ in range(40):
            addr = rng.choice((a, b))
            if rng.random() < 0.5:
                value = rng.randrange(256)
                assert await wb.write(ctx, sl.i, addr, value, keep=rng.random() < 0.5) == 0
                expect[addr] = value
            else:
                data, err = await wb.read(ctx, sl.i, addr, keep=rng.random() < 0.5)
                assert (data, err) == (expect[addr], 0)
        wb.idle(ctx, sl.i)
        assert await wb.write(ctx, sl.i, hole, 7) == 1
        data, err = await wb.read(ctx, sl.i, hole)
        assert (data, err) == (UNMAPPED_VALUE, 1)
        assert await wb.write(ctx, sl.i, REGMAP.threshold.offset, 1 << 20) == 0  # out of range: dropped
        data, _ = await wb.read(ctx, sl.i, a)
        assert data == expect[a]

    run(top, bench)


@BOTH_TIMINGS
def test_write_after_soft_reset_through_the_slice_is_held_off_not_lost(registered: bool) -> None:
    """The board's path: the SoC behind a register slice.  The write right after SOFT_RESET is not answered
    while the reset is pending and lands, after it, in the reset bank."""
    from amaranth import Module
    from amaranth.lib import wiring
    from plazer.gateware.bus import RegisterSlice
    from plazer.gateware.soc import PlazerSoC

    soc = PlazerSoC(taps=3, max_width=16, max_height=8, registered_bus=registered)
    top = Module()
    top.submodules.soc = soc
    top.submodules.slice = sl = RegisterSlice(soc.addr_width)
    wiring.connect(top, sl.o, soc.bus)
    ctrl, thr = REGMAP.ctrl, REGMAP.threshold

    async def bench(ctx: object) -> None:
        assert await wb.write(ctx, sl.i, thr.offset, 99) == 0
        assert await wb.write(ctx, sl.i, ctrl.offset, ctrl.soft_reset.mask, keep=True) == 0
        assert await wb.write(ctx, sl.i, thr.offset, 42, keep=True) == 0
        wb.idle(ctx, sl.i)
        data, err = await wb.read(ctx, sl.i, thr.offset)
        assert (data, err) == (42, 0)
        data, _ = await wb.read(ctx, sl.i, REGMAP.id.offset)
        assert data == REGMAP.id.reset

    run(top, bench)
