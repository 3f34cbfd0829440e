"""The gateware packetizer's bytes are exactly plazer.packets.encode_packet's, under stalls on both sides."""

from __future__ import annotations

import numpy as np
from amaranth.sim import Simulator
from hypothesis import given, settings
from hypothesis import strategies as st
from plazer.gateware.packetizer import ResultsPacketizer

from plazer import packets as K


@st.composite
def packet(draw: st.DrawFn, frame: int) -> K.ResultsPacket:
    on = sorted(draw(st.sets(st.integers(0, K.MAX_PACKET_WINDOWS - 1), min_size=1, max_size=4)))
    windows = []
    for i in on:
        axis = draw(st.sampled_from([1, 2, 3]))
        x0, y0 = draw(st.integers(0, 4090)), draw(st.integers(0, 4090))
        x1, y1 = x0 + draw(st.integers(1, min(5, 4096 - x0))), y0 + draw(st.integers(1, min(5, 4096 - y0)))
        n = (x1 - x0 if axis & 1 else 0) + (y1 - y0 if axis & 2 else 0)
        pos = draw(st.lists(st.integers(0, 0xFFFF), min_size=n, max_size=n))
        nc = x1 - x0 if axis & 1 else 0
        windows.append(K.window_result(i, axis, (x0, y0, x1, y1), pos[:nc], pos[nc:]))
    return K.ResultsPacket(frame, draw(st.integers(0, (1 << 64) - 1)), draw(st.integers(0, 0xFFFF)),
                           draw(st.sampled_from([4, 5, 6])), tuple(windows), draw(st.sampled_from([0, 1, 3])))


def run(pkts: list[K.ResultsPacket], in_gap: float, out_ready: float, seed: int) -> list[tuple[int, int]]:
    dut = ResultsPacketizer()
    sim = Simulator(dut)
    sim.add_clock(1e-8)
    rng = np.random.default_rng(seed)
    out: list[tuple[int, int]] = []
    total = sum(len(K.encode_packet(p)) for p in pkts)

    async def source(ctx: object) -> None:
        for p in pkts:
            by_index = {w.index: w for w in p.windows}
            ctx.set(dut.header, {
                "frame": p.frame, "timestamp": p.timestamp, "errors": p.errors, "frac_bits": p.frac_bits,
                "flags": p.flags,
                "windows": [{"axis": by_index[k].axis, "x0": by_index[k].x0, "y0": by_index[k].y0,
                             "x1": by_index[k].x1, "y1": by_index[k].y1} if k in by_index else
                            {"axis": 0, "x0": 0, "y0": 0, "x1": 0, "y1": 0} for k in range(K.MAX_PACKET_WINDOWS)]})
            pos = np.concatenate([np.concatenate([w.columns, w.rows]) for w in p.windows]).tolist()
            for k, v in enumerate(pos):
                while rng.random() < in_gap:
                    ctx.set(dut.i.valid, 0)
                    await ctx.tick()
                ctx.set(dut.i.payload, {"pos": v, "last": k == len(pos) - 1})
                ctx.set(dut.i.valid, 1)
                await ctx.tick().until(dut.i.ready)
            ctx.set(dut.i.valid, 0)
            # the header stays until the packet is out: the next frame's would otherwise be sampled late
            while sum(last for _, last in out) < pkts.index(p) + 1:
                await ctx.tick()

    async def sink(ctx: object) -> None:
        while len(out) < total:
            ready = int(rng.random() < out_ready)
            ctx.set(dut.o.ready, ready)
            _, _, valid, payload = await ctx.tick().sample(dut.o.valid, dut.o.payload)
            if valid and ready:
                out.append((payload.data, payload.last))

    sim.add_testbench(source, background=True)
    sim.add_testbench(sink)
    sim.run()
    return out


@settings(max_examples=10, deadline=None)
@given(data=st.data(), n=st.integers(1, 2), in_gap=st.floats(0, 0.5), out_ready=st.floats(0.3, 1.0),
       seed=st.integers(0, 99))
def test_packet_bytes_match_the_host_encoder_and_decode(data: st.DataObject, n: int, in_gap: float,
                                                       out_ready: float, seed: int) -> None:
    pkts = [data.draw(packet(f)) for f in range(n)]
    out = run(pkts, in_gap, out_ready, seed)
    wire = b"".join(K.encode_packet(p) for p in pkts)
    assert bytes(b for b, _ in out) == wire
    ends = np.cumsum([len(K.encode_packet(p)) for p in pkts]) - 1
    assert [i for i, (_, last) in enumerate(out) if last] == ends.tolist()
    reader = K.PacketReader()
    assert reader.feed(wire) == pkts and reader.corrupt == 0
