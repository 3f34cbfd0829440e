"""AXI3 slave (HPS lightweight bridge side) in Amaranth's simulator, driven like the HPS drives it."""

from __future__ import annotations

from amaranth import Module
from amaranth.lib import wiring
from amaranth.sim import Simulator
from plazer.gateware.bridges.axi3 import BURST_FIXED, BURST_INCR, BURST_WRAP, AXI3ToTxn
from plazer.gateware.bridges.txn import TxnMemory


def run(bench: object, *, slverr: bool = False, latency: int = 0) -> None:
    m = Module()
    m.submodules.dut = dut = AXI3ToTxn(slverr=slverr)
    m.submodules.mem = mem = TxnMemory(64, latency=latency)
    wiring.connect(m, dut.txn, mem.bus)
    sim = Simulator(m)
    sim.add_clock(1e-6)

    async def tb(ctx: object) -> None:
        await bench(ctx, dut.axi)

    sim.add_testbench(tb)
    sim.run()


async def axi_write(ctx: object, axi: object, addr: int, data: list[int], *, burst: int = BURST_INCR,
                    strb: int = 0xF, awid: int = 0x5A5, b_delay: int = 0) -> int:
    ctx.set(axi.awid, awid)
    ctx.set(axi.awaddr, addr)
    ctx.set(axi.awlen, len(data) - 1)
    ctx.set(axi.awsize, 2)
    ctx.set(axi.awburst, burst)
    ctx.set(axi.awvalid, 1)
    await ctx.tick().until(axi.awready)
    ctx.set(axi.awvalid, 0)
    for i, d in enumerate(data):
        ctx.set(axi.wdata, d)
        ctx.set(axi.wstrb, strb)
        ctx.set(axi.wlast, i == len(data) - 1)
        ctx.set(axi.wvalid, 1)
        await ctx.tick().until(axi.wready)
    ctx.set(axi.wvalid, 0)
    for _ in range(b_delay):
        await ctx.tick()
    ctx.set(axi.bready, 1)
    bid, bresp = await ctx.tick().sample(axi.bid, axi.bresp).until(axi.bvalid)
    ctx.set(axi.bready, 0)
    assert bid == awid
    return bresp


async def axi_read(ctx: object, axi: object, addr: int, n: int, *, burst: int = BURST_INCR,
                   arid: int = 0x123, r_delay: int = 0) -> tuple[list[int], list[int]]:
    ctx.set(axi.arid, arid)
    ctx.set(axi.araddr, addr)
    ctx.set(axi.arlen, n - 1)
    ctx.set(axi.arsize, 2)
    ctx.set(axi.arburst, burst)
    ctx.set(axi.arvalid, 1)
    await ctx.tick().until(axi.arready)
    ctx.set(axi.arvalid, 0)
    data, resps = [], []
    for i in range(n):
        for _ in range(r_delay):
            await ctx.tick()
        ctx.set(axi.rready, 1)
        d, r, last, rid = await ctx.tick().sample(axi.rdata, axi.rresp, axi.rlast, axi.rid).until(axi.rvalid)
        ctx.set(axi.rready, 0)
        assert rid == arid and last == (i == n - 1)
        data.append(d)
        resps.append(r)
    return data, resps


def test_single_and_incr_bursts() -> None:
    async def bench(ctx: object, axi: object) -> None:
        assert await axi_write(ctx, axi, 0x10, [0xDEADBEEF]) == 0
        assert (await axi_read(ctx, axi, 0x10, 1))[0] == [0xDEADBEEF]
        words = [0x1000 + i for i in range(16)]
        assert await axi_write(ctx, axi, 0x40, words, b_delay=3) == 0
        assert (await axi_read(ctx, axi, 0x40, 16, r_delay=2))[0] == words

    run(bench, latency=2)


def test_fixed_burst_is_a_fifo_push_and_wrap_wraps() -> None:
    async def bench(ctx: object, axi: object) -> None:
        assert await axi_write(ctx, axi, 0x20, [1, 2, 3, 4], burst=BURST_FIXED) == 0
        assert (await axi_read(ctx, axi, 0x20, 2))[0] == [4, 0]
        await axi_write(ctx, axi, 0x80, [10, 11, 12, 13])
        # WRAP of 4 beats starting at the third word of the 16-byte block 0x80..0x8F
        assert (await axi_read(ctx, axi, 0x88, 4, burst=BURST_WRAP))[0] == [12, 13, 10, 11]
        assert (await axi_read(ctx, axi, 0x84, 3, burst=BURST_FIXED))[0] == [11, 11, 11]

    run(bench)


def test_write_strobes() -> None:
    async def bench(ctx: object, axi: object) -> None:
        await axi_write(ctx, axi, 0x0, [0x11223344])
        await axi_write(ctx, axi, 0x0, [0xAABBCCDD], strb=0b0101)
        assert (await axi_read(ctx, axi, 0x0, 1))[0] == [0x11BB33DD]

    run(bench)


def test_unmapped_answers_okay_with_defined_value_or_slverr() -> None:
    async def bench_okay(ctx: object, axi: object) -> None:
        data, resps = await axi_read(ctx, axi, 4 * 63, 2)
        assert data == [0, TxnMemory.ERR_VALUE] and resps == [0, 0]
        assert await axi_write(ctx, axi, 4 * 64, [1]) == 0

    async def bench_err(ctx: object, axi: object) -> None:
        data, resps = await axi_read(ctx, axi, 4 * 63, 2)
        assert resps == [0, 2]
        assert await axi_write(ctx, axi, 4 * 62, [1, 2, 3]) == 2
        assert await axi_write(ctx, axi, 4 * 62, [1, 2]) == 0

    run(bench_okay)
    run(bench_err, slverr=True)


def test_simultaneous_read_and_write_both_complete() -> None:
    async def bench(ctx: object, axi: object) -> None:
        await axi_write(ctx, axi, 0x30, [77])
        # present both address channels in the same cycle; the slave takes one, then the other
        ctx.set(axi.awaddr, 0x34)
        ctx.set(axi.awlen, 0)
        ctx.set(axi.awsize, 2)
        ctx.set(axi.awburst, BURST_INCR)
        ctx.set(axi.awvalid, 1)
        ctx.set(axi.araddr, 0x30)
        ctx.set(axi.arlen, 0)
        ctx.set(axi.arsize, 2)
        ctx.set(axi.arburst, BURST_INCR)
        ctx.set(axi.arvalid, 1)
        ctx.set(axi.wdata, 88)
        ctx.set(axi.wstrb, 0xF)
        ctx.set(axi.wlast, 1)
        ctx.set(axi.wvalid, 1)
        ctx.set(axi.bready, 1)
        ctx.set(axi.rready, 1)
        got_b = got_r = False
        rdata = None
        for _ in range(50):
            # values sampled at the clock edge: a handshake happened where valid and ready were both high
            _, _, awr, arr, wr, bv, rv, rd = await ctx.tick().sample(
                axi.awready, axi.arready, axi.wready, axi.bvalid, axi.rvalid, axi.rdata)
            if awr:
                ctx.set(axi.awvalid, 0)
            if arr:
                ctx.set(axi.arvalid, 0)
            if wr:
                ctx.set(axi.wvalid, 0)
            got_b |= bool(bv)
            if rv:
                got_r, rdata = True, rd
        ctx.set(axi.bready, 0)
        ctx.set(axi.rready, 0)
        assert got_b and got_r and rdata == 77
        assert (await axi_read(ctx, axi, 0x34, 1))[0] == [88]

    run(bench)
