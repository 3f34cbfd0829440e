"""Amaranth-simulator harness of the camera input: a sensor model on the pins, a stalling pipeline behind.

Both clocks are real simulator clocks, so the ratio of PCLK to the pipeline clock is whatever the caller
chooses; the AsyncFIFO and pulse synchronisers cross between them exactly as on a board.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from plazer.gateware.dvp import DVPInput

from plazer.pixelformat import PixelFormat, frame_size

from .sensor import SensorTiming, camera_simulator, play


@dataclass
class DVPRun:
    """What came out: the pixels the pipeline accepted, split into frames at ``first``, and the registers."""

    frames: list[np.ndarray] = field(default_factory=list)  # RGB888 (height, width, 3) per delivered frame
    lines_ok: list[bool] = field(default_factory=list)  # every line of the frame ended with ``last``
    registers: dict[str, int] = field(default_factory=dict)


def run_dvp(timing: SensorTiming, frames: Sequence[np.ndarray], *, fmt: PixelFormat = PixelFormat.RGB565,
            swap: bool = False, width: int | None = None, height: int | None = None,
            pclk_ns: float = 10, sync_ns: float = 7, ready: float | Sequence[float] = 1.0,
            accept: Sequence[bool] | None = None, fifo_depth: int = 32, seed: int = 1,
            tail_lines: int = 4) -> DVPRun:
    """Play ``frames`` (sensor bytes, one row per line) through a :class:`DVPInput` and collect its output.

    ``ready`` is the chance per pipeline clock that the pipeline takes a pixel (random stalls), or one
    such chance per frame the sensor plays;
    ``accept[k]`` whether the pipeline can take frame ``k``.  After the frames the sensor idles for
    ``tail_lines`` lines with a final VSYNC, so the last frame's size is measured too.
    """
    dut = DVPInput(max_width=max(timing.width, 16), max_height=max(timing.height, 16), fifo_depth=fifo_depth)
    size = frame_size(fmt, timing.width, timing.height)  # the pipeline's frame: the red sites' in RAW8
    sim = camera_simulator("dvp", dut, pclk_ns=pclk_ns, sync_ns=sync_ns)
    rng = np.random.default_rng(seed)
    pixels: list[tuple[int, int, int, int, int]] = []
    out = DVPRun()
    chance = [ready] * (len(frames) + 1) if isinstance(ready, (int, float)) else [*ready, 1.0]
    playing = [0]

    async def sensor(ctx: object) -> None:
        ctx.set(dut.config, {"enable": 1, "format": fmt, "swap": int(swap),
                             "width": width or size[0], "height": height or size[1]})
        for k, frame in enumerate(frames):
            ctx.set(dut.accept, 1 if accept is None else int(accept[k]))
            playing[0] = k
            await play(ctx, dut.pads, timing, [frame])
        playing[0] = len(frames)
        tail = SensorTiming(timing.width, 0, timing.h_blank, 1, tail_lines, 0, timing.bytes_per_pixel)
        await play(ctx, dut.pads, tail, [np.zeros((0, 0), np.uint8)])
        for _ in range(tail_lines * timing.line_pclks):
            await ctx.tick("pclk")
        for name in ("width", "height", "frame_period", "frames", "dropped"):
            out.registers[name] = ctx.get(getattr(dut, name))
        errors = ctx.get(dut.errors)
        out.registers["size_mismatch"] = int(errors.size_mismatch)
        out.registers["overflow"] = int(errors.overflow)

    async def pipeline(ctx: object) -> None:
        while True:
            take = int(rng.random() < chance[playing[0]])
            ctx.set(dut.o.ready, take)
            _, _, valid, p = await ctx.tick().sample(dut.o.valid, dut.o.payload)
            if valid and take:
                pixels.append((p.r, p.g, p.b, p.first, p.last))

    sim.add_testbench(sensor)
    sim.add_testbench(pipeline, background=True)
    sim.run()
    _split(pixels, out)
    return out


def _split(pixels: list[tuple[int, int, int, int, int]], out: DVPRun) -> None:
    starts = [i for i, p in enumerate(pixels) if p[3]] + [len(pixels)]
    for a, b in zip(starts, starts[1:]):
        frame = pixels[a:b]
        ends = [i for i, p in enumerate(frame) if p[4]]
        width = ends[0] + 1 if ends else len(frame)
        regular = bool(ends) and len(frame) % width == 0 and ends == list(range(width - 1, len(frame), width))
        out.lines_ok.append(regular)
        rgb = np.array([p[:3] for p in frame], dtype=np.uint8)
        out.frames.append(rgb.reshape(-1, width, 3) if regular else rgb.reshape(1, -1, 3))
