"""The pixel port's word-to-pixel unpacker: 3 words -> 4 pixels, one pixel per clock, stalls on both sides."""

from __future__ import annotations

import numpy as np
from amaranth.sim import Simulator
from plazer.gateware.soc import PixelUnpacker
from plazer.gateware.stream import get, put

from plazer.regmap import pack_pixels, pixel_words


def _run(n_pixels: int, seed: int, in_gap: float, out_stall: float) -> tuple[list[int], list[int], int]:
    rng = np.random.default_rng(seed)
    frame = rng.integers(0, 256, size=(1, n_pixels, 3), dtype=np.uint8)
    words = [int(w) for w in pack_pixels(frame)]
    assert len(words) == pixel_words(n_pixels, 1)
    dut = PixelUnpacker()
    got: list[int] = []
    cycles = [0]
    clock = [0]

    async def feed(ctx: object) -> None:
        for w in words:
            while in_gap and rng.random() < in_gap:
                await ctx.tick()
            await put(ctx, dut.i, w)

    async def drain(ctx: object) -> None:
        while len(got) < n_pixels:
            while out_stall and rng.random() < out_stall:
                await ctx.tick()
            p = await get(ctx, dut.o)
            got.append(int(p.r) | int(p.g) << 8 | int(p.b) << 16)
        cycles[0] = clock[0]

    async def count(ctx: object) -> None:
        while True:
            await ctx.tick()
            clock[0] += 1

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(feed)
    sim.add_testbench(drain)
    sim.add_testbench(count, background=True)
    sim.run()
    expect = [int(p[0]) | int(p[1]) << 8 | int(p[2]) << 16 for p in frame.reshape(-1, 3)]
    return got, expect, cycles[0]


def test_unpacker_full_rate_no_bubbles() -> None:
    got, expect, cycles = _run(64, 1, 0.0, 0.0)
    assert got == expect
    assert cycles <= 64 + 3  # one pixel per clock once the first word is in


def test_unpacker_with_stalls_on_both_sides() -> None:
    for seed, n in enumerate((1, 2, 3, 5, 37, 100)):
        got, expect, _ = _run(n, seed, 0.3, 0.3)
        assert got == expect, n
