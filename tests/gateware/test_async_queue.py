"""The camera input's clock-crossing FIFO (:class:`AsyncQueue`): order and capacity across two unrelated clocks
under gaps and stalls, and a clean restart after a write-domain reset."""

from __future__ import annotations

import numpy as np
from amaranth.hdl import ClockDomain, Module
from amaranth.sim import Simulator
from plazer.gateware.stream import AsyncQueue


def _sim(depth: int) -> tuple[AsyncQueue, Simulator, ClockDomain]:
    m = Module()
    m.domains.w = cd_w = ClockDomain("w")
    m.domains.sync = ClockDomain("sync")
    m.submodules.dut = dut = AsyncQueue(width=16, depth=depth, w_domain="w")
    sim = Simulator(m)
    sim.add_clock(13e-9, domain="w")
    sim.add_clock(7e-9, domain="sync")
    return dut, sim, cd_w


def _run(n: int, depth: int, seed: int, w_gap: float, r_stall: float) -> tuple[list[int], list[int]]:
    rng = np.random.default_rng(seed)
    words = [int(v) for v in rng.integers(0, 1 << 16, size=n)]
    dut, sim, _ = _sim(depth)
    got: list[int] = []

    async def writer(ctx: object) -> None:
        i = 0
        while i < n:
            on = not (w_gap and rng.random() < w_gap)
            ctx.set(dut.w_en, on)
            ctx.set(dut.w_data, words[i])
            _, _, rdy = await ctx.tick("w").sample(dut.w_rdy)
            i += int(on and rdy)
        ctx.set(dut.w_en, 0)

    async def reader(ctx: object) -> None:
        while len(got) < n:
            en = not (r_stall and rng.random() < r_stall)
            ctx.set(dut.r_en, en)
            _, _, rdy, data = await ctx.tick().sample(dut.r_rdy, dut.r_data)
            if en and rdy:
                got.append(data)

    sim.add_testbench(writer, background=True)
    sim.add_testbench(reader)
    sim.run()
    return got, words


async def _drain(ctx: object, dut: object, clocks: int = 40) -> list[int]:
    """Stop writing and read for ``clocks`` read-domain clocks: every word that came out, in order."""
    ctx.set(dut.w_en, 0)
    ctx.set(dut.r_en, 1)
    out = []
    for _ in range(clocks):
        _, _, rdy, data = await ctx.tick().sample(dut.r_rdy, dut.r_data)
        out.extend([data] if rdy else [])
    return out


def test_order_under_gaps_and_stalls() -> None:
    for seed, (depth, w_gap, r_stall) in enumerate(((4, 0.0, 0.0), (8, 0.0, 0.8), (16, 0.5, 0.3), (64, 0.2, 0.6))):
        got, words = _run(200, depth, seed, w_gap, r_stall)
        assert got == words, (depth, w_gap, r_stall)


def test_takes_exactly_depth_words_while_the_reader_waits() -> None:
    dut, sim, _ = _sim(8)
    taken = []

    async def bench(ctx: object) -> None:
        ctx.set(dut.w_en, 1)
        for k in range(40):
            ctx.set(dut.w_data, k)
            _, _, rdy = await ctx.tick("w").sample(dut.w_rdy)
            taken.extend([k] if rdy else [])
        out = await _drain(ctx, dut)
        assert out == taken

    sim.add_testbench(bench)
    sim.run()
    assert taken == list(range(8))


def test_write_domain_reset_empties_it_and_it_runs_on() -> None:
    dut, sim, cd_w = _sim(8)

    async def bench(ctx: object) -> None:
        ctx.set(dut.w_en, 1)
        for k in range(5):
            ctx.set(dut.w_data, k)
            await ctx.tick("w")
        ctx.set(dut.w_en, 0)
        ctx.set(cd_w.rst, 1)
        await ctx.tick().repeat(5)  # a domain's own tick refuses to wait through its reset
        ctx.set(cd_w.rst, 0)
        for _ in range(10):
            _, _, rdy = await ctx.tick().sample(dut.r_rdy)
            assert not rdy
        ctx.set(dut.w_en, 1)
        for k in range(100, 120):
            ctx.set(dut.w_data, k)
            _, _, rdy = await ctx.tick("w").sample(dut.w_rdy)
            assert rdy or k >= 108
            if not rdy:
                break
        out = await _drain(ctx, dut)
        assert out == list(range(100, 108))

    sim.add_testbench(bench)
    sim.run()
