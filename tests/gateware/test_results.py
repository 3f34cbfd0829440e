"""ResultsBuffer: the host reads frame N while frame N+1 is being written; banks swap on ``last``."""

from __future__ import annotations

from amaranth.sim import Simulator
from plazer.gateware import ResultsBuffer


def test_double_buffer() -> None:
    dut = ResultsBuffer(16, 8)
    frames = [([100 + i for i in range(5)], [200 + i for i in range(3)]),
              ([300 + i for i in range(6)], [400 + i for i in range(4)])]
    seen: dict = {}

    async def read(ctx: object, n_cols: int, n_rows: int) -> tuple[list, list]:
        cols, rows = [], []
        for i in range(n_cols):
            ctx.set(dut.col_addr, i)
            await ctx.tick().repeat(dut.READ_LATENCY)
            cols.append(ctx.get(dut.col_data))
        for i in range(n_rows):
            ctx.set(dut.row_addr, i)
            await ctx.tick().repeat(dut.READ_LATENCY)
            rows.append(ctx.get(dut.row_data))
        return cols, rows

    async def bench(ctx: object) -> None:
        done_pulses = 0
        for k, (cols, rows) in enumerate(frames):
            beats = [(0, i, p) for i, p in enumerate(cols)] + [(1, i, p) for i, p in enumerate(rows)]
            for n, (axis, idx, pos) in enumerate(beats):
                ctx.set(dut.i.payload, {"pos": pos, "axis": axis, "index": idx, "last": n == len(beats) - 1})
                ctx.set(dut.i.valid, 1)
                await ctx.tick()
                ctx.set(dut.i.valid, 0)
                done_pulses += ctx.get(dut.done)
                if k == 1 and n == 3:  # frame 1 half written: frame 0 is still what the host reads
                    seen["during"] = await read(ctx, 5, 3)
            await ctx.tick()
            done_pulses += ctx.get(dut.done)
            seen[k] = (await read(ctx, len(cols), len(rows)), ctx.get(dut.columns), ctx.get(dut.rows))
        seen["pulses"] = done_pulses
        seen["count"] = ctx.get(dut.frame_count)

    sim = Simulator(dut)
    sim.add_clock(1e-8)
    sim.add_testbench(bench)
    sim.run()
    assert seen[0] == ((frames[0][0], frames[0][1]), 5, 3)
    assert seen["during"] == (frames[0][0], frames[0][1])
    assert seen[1] == ((frames[1][0], frames[1][1]), 6, 4)
    assert seen["pulses"] == 2 and seen["count"] == 2
