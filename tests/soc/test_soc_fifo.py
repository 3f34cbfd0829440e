"""The pixel FIFO (:class:`BlockQueue`: block RAM with a registered read, prefetched into flip-flops): order,
capacity, level."""

from __future__ import annotations

import numpy as np
from amaranth.sim import Simulator
from plazer.gateware.stream import BlockQueue


def _run(n: int, depth: int, seed: int, w_gap: float, r_stall: float) -> tuple[list[int], list[int], int]:
    """Push ``n`` random words with random gaps, pop with random stalls; check ``level`` every clock."""
    rng = np.random.default_rng(seed)
    words = [int(w) for w in rng.integers(0, 1 << 32, size=n, dtype=np.uint64)]
    dut = BlockQueue(32, depth)
    got: list[int] = []
    cycles = [0]

    async def bench(ctx: object) -> None:
        level = 0
        i = 0
        while len(got) < n:
            w_en = i < n and not (w_gap and rng.random() < w_gap)
            r_en = not (r_stall and rng.random() < r_stall)
            ctx.set(dut.i.valid, w_en)
            if w_en:
                ctx.set(dut.i.payload, words[i])
            ctx.set(dut.o.ready, r_en)
            assert ctx.get(dut.level) == level
            assert ctx.get(dut.i.ready) == (level < depth)
            wrote = w_en and ctx.get(dut.i.ready)
            read = r_en and ctx.get(dut.o.valid)
            if read:
                got.append(ctx.get(dut.o.payload))
            await ctx.tick()
            cycles[0] += 1
            level += int(wrote) - int(read)
            i += int(wrote)

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return got, words, cycles[0]


def test_fifo_full_rate() -> None:
    got, words, cycles = _run(200, 512, 1, 0.0, 0.0)
    assert got == words
    assert cycles <= 200 + 6  # one word per clock after the read latency


def test_fifo_fills_to_depth_and_keeps_order_under_stalls() -> None:
    for seed, (depth, w_gap, r_stall) in enumerate(((8, 0.0, 0.9), (16, 0.3, 0.5), (5, 0.5, 0.2), (512, 0.1, 0.6))):
        got, words, _ = _run(300, depth, seed, w_gap, r_stall)
        assert got == words, (depth, w_gap, r_stall)


def test_fifo_reaches_full() -> None:
    """With the reader stalled the FIFO takes exactly ``depth`` words, then refuses."""
    dut = BlockQueue(32, 8)

    async def bench(ctx: object) -> None:
        for k in range(10):
            ctx.set(dut.i.valid, 1)
            ctx.set(dut.i.payload, k)
            await ctx.tick()
        assert ctx.get(dut.level) == 8 and not ctx.get(dut.i.ready)
        ctx.set(dut.i.valid, 0)
        ctx.set(dut.o.ready, 1)
        out = []
        for _ in range(20):
            if ctx.get(dut.o.valid):
                out.append(ctx.get(dut.o.payload))
            await ctx.tick()
        assert out == list(range(8)) and ctx.get(dut.level) == 0

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()



def _skid_run(seed: int, w_gap: float, r_stall: float) -> tuple[list[int], list[int], int]:
    """200 beats through a skid buffer with random gaps and stalls: (got, sent, clocks)."""
    from plazer.gateware.stream import SkidBuffer

    rng = np.random.default_rng(seed)
    words = [int(w) for w in rng.integers(0, 1 << 24, size=200)]
    dut = SkidBuffer(24)
    got: list[int] = []
    clocks = [0]

    async def bench(ctx: object) -> None:
        i = 0
        while len(got) < len(words):
            valid = i < len(words) and not (w_gap and rng.random() < w_gap)
            ctx.set(dut.i.valid, valid)
            ctx.set(dut.i.payload, words[i] if i < len(words) else 0)
            ready_before = ctx.get(dut.i.ready)
            ctx.set(dut.o.ready, not (r_stall and rng.random() < r_stall))
            assert ctx.get(dut.i.ready) == ready_before  # i.ready does not follow o.ready
            if ctx.get(dut.o.ready) and ctx.get(dut.o.valid):
                got.append(ctx.get(dut.o.payload))
            i += int(valid and ctx.get(dut.i.ready))
            await ctx.tick()
            clocks[0] += 1

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return got, words, clocks[0]


def test_skid_buffer_keeps_order_at_full_rate_under_random_stalls() -> None:
    """The skid buffer in front of the pipeline and the packet link: every beat once and in order whatever
    the stalls on either side, one beat per clock when neither side stalls."""
    for seed, (w_gap, r_stall) in enumerate(((0.0, 0.0), (0.0, 0.5), (0.4, 0.3), (0.2, 0.8))):
        got, words, clocks = _skid_run(seed, w_gap, r_stall)
        assert got == words, (w_gap, r_stall)
        if not (w_gap or r_stall):
            assert clocks == len(words) + 1  # one beat per clock, a clock of latency
