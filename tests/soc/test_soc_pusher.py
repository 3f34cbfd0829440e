"""The in-design pixel pusher of the Amaranth backend makes the same bus transactions as a Python bus master."""

from __future__ import annotations

import numpy as np
from plazer.sim import busmaster as wb
from plazer.sim.amaranth_soc import AmaranthTransport

from plazer.device import Device
from plazer.model import Config, process


class _PythonPush(AmaranthTransport):
    """The pixel push as a testbench loop, one bus clock per word (how the transport pushed before)."""

    def _push_fifo(self, data_addr: int, level_addr: int, depth: int, words: np.ndarray, timeout_s: float) -> None:
        vals = [int(w) for w in np.asarray(words, dtype=np.uint32)]

        async def op(ctx: object, bus: object) -> None:
            i = 0
            while i < len(vals):
                level, _ = await wb.read(ctx, bus, level_addr)
                self.polls += 1
                if depth - level > 0:
                    k = min(depth - level, len(vals) - i)
                    await wb.write_burst(ctx, bus, data_addr, vals[i:i + k])
                    i += k

        self._call(op)


def _run(t: AmaranthTransport, frame: np.ndarray) -> tuple:
    dev = Device.open(t)
    cfg = dev.configure(Config.from_sigma(1.0, 3, threshold=40))
    c0 = t.cycles
    pos = dev.process(frame)
    st = dev.status()
    return pos, process(frame, cfg), st.cycles, st.stall_cycles, t.cycles - c0, t.polls


def test_pusher_matches_python_bus_master() -> None:
    rng = np.random.default_rng(4)
    frame = rng.integers(0, 256, (9, 13, 3), dtype=np.uint8)
    kw = {"taps": 3, "max_width": 16, "max_height": 16, "fifo_depth": 8}  # a small FIFO: many level polls
    fast = _run(AmaranthTransport(**kw), frame)
    slow = _run(_PythonPush(**kw), frame)
    assert fast[0] == fast[1] and slow[0] == slow[1]
    # CYCLES, STALL_CYCLES, clocks of the whole sequence and level reads: the same transactions, clock for clock
    assert fast[2:] == slow[2:]
    assert fast[5] > 1


def test_pusher_stops_on_a_full_fifo() -> None:
    """A FIFO that never frees space: the pusher only polls the level, and ``stop`` ends the push."""
    from amaranth.sim import Simulator
    from plazer.sim.pusher import PixelPusher

    p = PixelPusher(8, 4)
    seen: dict = {}

    async def subordinate(ctx: object) -> None:  # acks every access at once, reads say "full" (level 4)
        async for _, _, cyc, we in ctx.tick().sample(p.bus.cyc, p.bus.we):
            ctx.set(p.bus.ack, cyc)
            ctx.set(p.bus.dat_r, 4)
            seen["wrote"] = seen.get("wrote", False) or bool(cyc and we)

    async def bench(ctx: object) -> None:
        ctx.set(p.count, 3)
        ctx.set(p.depth, 4)
        ctx.set(p.go, 1)
        await ctx.tick()
        ctx.set(p.go, 0)
        await ctx.tick().repeat(20)
        seen["active"] = ctx.get(p.active)
        ctx.set(p.stop, 1)
        await ctx.tick()
        ctx.set(p.stop, 0)
        await ctx.tick()
        seen["after"] = (ctx.get(p.active), ctx.get(p.pushed), ctx.get(p.level), ctx.get(p.polls))

    sim = Simulator(p)
    sim.add_clock(1e-8)
    sim.add_process(subordinate)
    sim.add_testbench(bench)
    sim.run()
    assert seen["active"] == 1 and not seen["wrote"]
    active, pushed, level, polls = seen["after"]
    assert (active, pushed, level) == (0, 0, 4) and polls >= 10
