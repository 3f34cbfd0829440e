"""The standalone live chain in simulation: a sensor model on the camera pins, packets out, on two clocks.

:func:`run_amaranth` runs :class:`~plazer.gateware.live.LiveChain` in Amaranth's simulator (small frames:
the unit tests); it takes the sensor's bytes frame by frame with a :class:`~plazer.sensors.SensorTiming`
and returns the packet bytes the chain sent, for :class:`plazer.packets.PacketReader`.
Full frames of every sensor mode run on the board's design instead, the compiled camera SoC
(:mod:`plazer.sim.verilator_camera`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from plazer.gateware.laser import LaserMode
from plazer.gateware.live import LiveChain

from plazer import model, spec
from plazer.pixelformat import PixelFormat
from plazer.sensors import SensorTiming

from .config import config_value
from .sensor import camera_simulator, waveform

__all__ = ["run_amaranth"]


def run_amaranth(timing: SensorTiming, frames: Sequence[np.ndarray], config: model.Config, *,
                 fmt: PixelFormat, swap: bool = False, taps: int = 3, pclk_ns: float = 10, clk_ns: float = 7,
                 tail_clocks: int | None = None, windows: Sequence[spec.Window] | None = None,
                 laser: LaserMode = LaserMode.ON, background: bool = False) -> bytes:
    """Play sensor ``frames`` into a small :class:`LiveChain` in Amaranth's simulator; the packet bytes."""
    chain = LiveChain(taps=taps, max_width=max(16, timing.width), max_height=max(16, timing.height),
                      background=background)
    sim = camera_simulator("chain", chain, pclk_ns=pclk_ns, sync_ns=clk_ns)
    out = bytearray()
    pipe = config_value(config, timing.width, timing.height, taps, windows=windows, units=chain.windows,
                        geometry=spec.Geometry(chain.dvp.max_width, chain.dvp.max_height))

    async def sensor(ctx: object) -> None:
        ctx.set(chain.config, pipe)
        ctx.set(chain.camera, {"enable": 1, "format": fmt, "swap": int(swap), "laser": laser})
        await ctx.tick("pclk").repeat(4)  # the laser mode through its synchroniser before the first VSYNC
        for frame in frames:
            for v, h, d in waveform(timing, frame):
                ctx.set(chain.pads.vsync, v)
                ctx.set(chain.pads.href, h)
                ctx.set(chain.pads.data, d)
                await ctx.tick("pclk")
        for _ in range(tail_clocks or 4 * (timing.width + timing.height) + 200):
            await ctx.tick()

    async def host(ctx: object) -> None:
        ctx.set(chain.o.ready, 1)
        while True:
            _, _, valid, payload = await ctx.tick().sample(chain.o.valid, chain.o.payload)
            if valid:
                out.append(payload.data)

    sim.add_testbench(sensor)
    sim.add_testbench(host, background=True)
    sim.run()
    return bytes(out)
