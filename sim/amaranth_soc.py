"""The reference simulator: the SoC in Amaranth's own simulator, driven by the same bus transactions as firmware.

The host driver (:class:`plazer.device.Device`) is ordinary synchronous code, while an Amaranth testbench is a
coroutine.  This transport bridges the two without threads: each call queues one bus operation for a
testbench that runs inside the simulator, then steps the simulator (``Simulator.advance``) until the operation
is done.  The simulator only runs while an operation is pending, so the cycle count is the bus traffic and
the hardware's own latency, exactly as on the compiled simulator (plazer.sim.verilator_soc).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from amaranth.sim import Simulator

from plazer import spec
from plazer.device import Transport, fifo_timeout
from plazer.regmap import FIFO_DEPTH

from . import busmaster as wb
from .camera import SimulatedCamera
from .sensor import PclkTop

__all__ = ["AmaranthTransport", "CLOCK_HZ"]

CLOCK_HZ = 150e6
_CHUNK = 256  # clocks between two looks at the in-design pixel pusher


class _CountingContext:
    """Testbench context that counts clock edges (the busmaster awaits ``tick()``)."""

    def __init__(self, ctx: object, owner: AmaranthTransport) -> None:
        self._ctx = ctx
        self._owner = owner
        self.set = ctx.set

    def tick(self) -> object:
        self._owner.cycles += 1
        return self._ctx.tick()

    def get(self, signal: object) -> int:
        raise RuntimeError("processes must sample values with tick().sample(), not get()")


class AmaranthTransport(Transport):
    name = "amaranth"
    has_irq = True

    def __init__(self, *, taps: int = spec.MAX_TAPS, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height, windows: int = spec.DEFAULT_WINDOWS,
                 fifo_depth: int = FIFO_DEPTH, vcd: str | None = None,
                 progress: Callable[[int], None] | None = None, camera: SimulatedCamera | None = None,
                 background: bool = False, clk_hz: float = CLOCK_HZ) -> None:
        """``camera``: build the SoC with a camera input and a packet output (``background``: and a
        background store), with that sensor on its pins; ``clk_hz`` sets the SCCB's rate divider (a slower
        clock than the real one makes the simulated SCCB take fewer clocks)."""
        from plazer.gateware.soc import PlazerSoC

        from plazer.regmap import pixel_words

        from .pusher import PixelPusher, SharedBus

        has_camera = camera is not None
        self.soc = PlazerSoC(taps=taps, max_width=max_width, max_height=max_height, windows=windows,
                             fifo_depth=fifo_depth, camera=has_camera, packets=has_camera, background=background,
                             clk_hz=clk_hz)
        self.window_bytes = self.soc.regmap.addr_bytes  # the build's address space, known before any probe
        # the pixel push runs as RTL beside the testbench: see push_fifo
        self.pusher = PixelPusher(self.soc.addr_width, pixel_words(max_width, max_height))
        self.top = SharedBus(self.soc, self.pusher)
        self.sim = Simulator(PclkTop(self.top) if has_camera else self.top)
        self.sim.add_clock(1 / CLOCK_HZ)
        self.camera = camera
        if camera is not None:
            camera.attach(self.sim, self.soc)
        self.sim.add_process(self._server)  # a process: no settle after each set
        self.cycles = 0
        self.polls = 0
        self.last_err = 0
        self.progress = progress  # called with the number of pixel words pushed so far
        self._op: Callable | None = None
        self._result: object = None
        self._vcd = None
        if vcd:
            self._vcd = self.sim.write_vcd(vcd)
            self._vcd.__enter__()

    # The testbench: waits for an operation, runs it, publishes the result.
    async def _server(self, ctx: object) -> None:
        cctx = _CountingContext(ctx, self)
        self._raw_ctx = ctx
        bus = self.top.bus
        wb.idle(ctx, bus)
        while True:
            if self._op is None:
                await ctx.tick()  # only runs while the host waits on an operation
                continue
            op, self._op = self._op, None
            self._result = await op(cctx, bus)
            self._done = True

    def _call(self, op: Callable) -> object:
        self._done = False
        self._op = op
        while not self._done:
            self.sim.advance()
        return self._result

    def _read32(self, addr: int) -> int:
        async def op(ctx: object, bus: object) -> int:
            data, self.last_err = await wb.read(ctx, bus, addr)
            return data

        return self._call(op)

    def _write32(self, addr: int, value: int) -> None:
        async def op(ctx: object, bus: object) -> None:
            self.last_err = await wb.write(ctx, bus, addr, value)

        self._call(op)

    def _write_burst(self, addr: int, words: object) -> None:
        vals = [int(w) for w in np.asarray(words, dtype=np.uint32)]

        async def op(ctx: object, bus: object) -> None:
            await wb.write_burst(ctx, bus, addr, vals)

        self._call(op)

    def _read_block(self, addr: int, n: int) -> np.ndarray:
        async def op(ctx: object, bus: object) -> list[int]:
            out = []
            for i in range(n):
                data, _ = await wb.read(ctx, bus, addr + 4 * i, keep=True)
                out.append(data)
            wb.idle(ctx, bus)
            return out

        return np.array(self._call(op), dtype=np.uint32)

    def _push_fifo(self, data_addr: int, level_addr: int, depth: int, words: np.ndarray, timeout_s: float) -> None:
        vals = [int(w) for w in np.asarray(words, dtype=np.uint32)]
        limit = int(timeout_s * CLOCK_HZ)
        p = self.pusher
        if not vals:
            return
        if len(vals) > p.words.depth:
            raise ValueError(f"{len(vals)} words do not fit the simulated pusher ({p.words.depth})")

        async def op(ctx: object, bus: object) -> tuple[int, int]:
            # The same transactions as Transport.push_fifo, made by PixelPusher inside the design: Python only
            # loads the words, then sleeps up to _CHUNK clocks at a time, never past the push's end (each word
            # left takes a clock at least), so the clock count is exactly that of a testbench doing the push.
            for i, v in enumerate(vals):
                ctx.set(p.words.data[i], v)
            for name, value in (("count", len(vals)), ("data_adr", data_addr >> 2),
                                ("level_adr", level_addr >> 2), ("depth", depth), ("go", 1)):
                ctx.set(getattr(p, name), value)
            _, _, clock0, polls0 = await ctx.tick().sample(self.top.clock, p.polls)
            ctx.set(p.go, 0)
            looks, pushed, since, last = 0, 0, clock0, 0
            while True:
                wait = min(_CHUNK, len(vals) - pushed)
                if wait > 1:  # wake half a clock before the wait-th edge from here, then take that edge
                    await self._raw_ctx.delay((wait - 0.5) / CLOCK_HZ)
                _, _, active, pushed, polls, level, clock = await ctx.tick().sample(
                    p.active, p.pushed, p.polls, p.level, self.top.clock)
                looks += 1
                if pushed != last:
                    since, last = clock, pushed
                    if self.progress:
                        self.progress(pushed)
                if not active:
                    break
                if clock - since > limit:  # the FIFO has had no room for too long: stop the pusher
                    ctx.set(p.stop, 1)
                    await ctx.tick()
                    ctx.set(p.stop, 0)
                    looks += 1
                    break
            self.cycles += clock - clock0 - looks  # the sleeps; ctx counted the ticks
            self.polls += polls - polls0
            return pushed, level if pushed < len(vals) else 0

        pushed, level = self._call(op)
        if pushed < len(vals):
            raise fifo_timeout(level_addr, level, depth, pushed, len(vals), f"{limit} clocks ({timeout_s} s)")

    def wait_irq(self, timeout_s: float) -> bool:
        limit = int(timeout_s * CLOCK_HZ)

        async def op(ctx: object, bus: object) -> bool:
            for _ in range(limit):
                _, _, irq = await ctx.tick().sample(self.soc.irq)
                if irq:
                    return True
            return False

        return self._call(op)

    def irq(self) -> bool:
        async def op(ctx: object, bus: object) -> bool:
            _, _, irq = await ctx.tick().sample(self.soc.irq)
            return bool(irq)

        return self._call(op)

    def tick(self, n: int = 1) -> None:
        async def op(ctx: object, bus: object) -> None:
            for _ in range(n):
                await ctx.tick()

        self._call(op)

    def close(self) -> None:
        if self._vcd is not None:
            self._vcd.__exit__(None, None, None)
            self._vcd = None
