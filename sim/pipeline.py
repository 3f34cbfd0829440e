"""Drive :class:`~plazer.gateware.pipeline.LaserLinePipeline` in Amaranth's simulator from Python.

This is the per-pixel testbench the tests use (random valid/ready stalls, malformed frames, aborts).  It is
flexible but slow (a few thousand pixels per second); full frames go through
:mod:`plazer.sim.fullframe`, which feeds pixels from inside the design.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from amaranth.sim import Simulator
from plazer.gateware.layouts import Axis, ErrorLayout
from plazer.gateware.pipeline import LaserLinePipeline
from plazer.gateware.stream import get, put

from plazer import model, spec

from .config import config_value, window_values

__all__ = ["config_value", "window_values", "frame_pixels", "put_frame", "get_frame", "Pixel", "SetConfig",
           "Background", "Abort", "ClearErrors", "Idle", "SimResult", "simulate", "simulate_frame", "simulate_windows",
           "results_to_positions", "results_to_windows"]


@dataclass(frozen=True)
class Pixel:
    r: int
    g: int
    b: int
    first: bool = False
    last: bool = False


@dataclass(frozen=True)
class SetConfig:
    value: dict


@dataclass(frozen=True)
class Background:
    """The background store's mode for the frames that follow (a pipeline built with one)."""

    mode: spec.BackgroundMode


@dataclass(frozen=True)
class Abort:
    pass


@dataclass(frozen=True)
class ClearErrors:
    pass


@dataclass(frozen=True)
class Idle:
    cycles: int


def frame_pixels(frame: np.ndarray, first: bool = True) -> Iterator[Pixel]:
    """A frame as a pixel stream: ``first`` on (0, 0), ``last`` on every line's last pixel."""
    h, w = frame.shape[:2]
    for y in range(h):
        for x in range(w):
            r, g, b = (int(v) for v in frame[y, x])
            yield Pixel(r, g, b, first and x == 0 and y == 0, x == w - 1)


async def put_frame(ctx: object, port: object, frame: np.ndarray) -> None:
    """Testbench: send ``frame`` (height x width x 3, uint8 RGB) on a
    :data:`~plazer.gateware.layouts.PixelLayout` stream the testbench drives, one
    :func:`~plazer.gateware.stream.put` per pixel, with the framing of :func:`frame_pixels`."""
    for p in frame_pixels(frame):
        await put(ctx, port, {"r": p.r, "g": p.g, "b": p.b, "first": p.first, "last": p.last})


async def get_frame(ctx: object, port: object) -> list[tuple[int, int, int, int]]:
    """Testbench: take one frame's results from a :class:`~plazer.gateware.layouts.ResultLayout` stream,
    up to the beat with ``last``; each beat as ``(axis, index, pos, window)``, the form
    :func:`results_to_windows` checks and decodes.

    Every beat is read with :func:`~plazer.gateware.stream.get`, i.e. as sampled at its transfer: reading
    ``payload`` after the clock edge instead would see the next beat and drop the frame's first result."""
    beats = []
    while True:
        b = await get(ctx, port)
        beats.append((int(b.axis), int(b.index), int(b.pos), int(b.window)))
        if b.last:
            return beats


@dataclass
class SimResult:
    frames: list = field(default_factory=list)  # one list of (axis, index, pos, window) per emitted frame
    errors: dict = field(default_factory=dict)
    cycles: int = 0


def results_to_windows(beats: list, windows: Sequence[spec.Window],
                       frac_bits: int = 6) -> tuple[model.Positions, ...]:
    """Check one frame's result order (per window that is on: its columns, then its rows) and return one
    :class:`~plazer.model.Positions` per window that is on, as :func:`plazer.model.process_windows` does."""
    expect, spans = [], []
    for n, w in enumerate(windows):
        if not w.on:
            continue
        cols = [(Axis.COLUMN, n, i) for i in range(w.x0, w.x1)] if w.has_cols else []
        rows = [(Axis.ROW, n, i) for i in range(w.y0, w.y1)] if w.has_rows else []
        spans.append((w, len(expect), len(cols), len(rows)))
        expect += cols + rows
    got = [(a, n, i) for a, i, _, n in beats]
    if got != expect:
        raise AssertionError(f"result order wrong: got {got[:8]}... ({len(got)} beats), expected {len(expect)}")
    pos = np.array([p for _, _, p, _ in beats], dtype=np.uint16)
    return tuple(model.Positions(columns=pos[at : at + nc], rows=pos[at + nc : at + nc + nr], frac_bits=frac_bits,
                                 window=w) for w, at, nc, nr in spans)


def results_to_positions(beats: list, width: int, height: int, frac_bits: int = 6) -> model.Positions:
    """Check one frame's result order (the default window: columns 0..w-1, then rows 0..h-1) and return its
    positions."""
    (whole,) = results_to_windows(beats, [spec.Window.full(width, height)], frac_bits)
    return model.Positions(whole.columns, whole.rows, frac_bits)


def simulate(
    items: Iterable,
    *,
    taps: int = 15,
    max_width: int = 64,
    max_height: int = 64,
    windows: int = spec.DEFAULT_WINDOWS,
    in_stall: float = 0.0,
    out_stall: float = 0.0,
    seed: int = 0,
    drain_cycles: int = 0,
    dut: LaserLinePipeline | None = None,
) -> SimResult:
    """Feed ``items`` (Pixel / SetConfig / Background / Abort / ClearErrors / Idle) and collect every
    result beat."""
    dut = dut or LaserLinePipeline(taps=taps, max_width=max_width, max_height=max_height, windows=windows)
    rng = random.Random(seed)
    items = list(items)
    res = SimResult()
    state = {"fed": False, "cur": [], "cycle": 0}

    async def feeder(ctx: object) -> None:
        for it in items:
            if isinstance(it, SetConfig):
                ctx.set(dut.config, it.value)
                ctx.set(dut.i.valid, 0)
                await ctx.tick().repeat(2)  # the framer samples config two clocks before a start-of-frame
            elif isinstance(it, Background):
                ctx.set(dut.background, it.mode)
            elif isinstance(it, Abort):
                ctx.set(dut.abort, 1)
                await ctx.tick()
                ctx.set(dut.abort, 0)
            elif isinstance(it, ClearErrors):
                ctx.set(dut.clear_errors, 1)
                await ctx.tick()
                ctx.set(dut.clear_errors, 0)
            elif isinstance(it, Idle):
                await ctx.tick().repeat(it.cycles)
            else:
                while in_stall and rng.random() < in_stall:
                    await ctx.tick()
                await put(ctx, dut.i, {"r": it.r, "g": it.g, "b": it.b, "first": it.first, "last": it.last})
        state["fed"] = True

    async def collector(ctx: object) -> None:
        while True:
            ready = not (out_stall and rng.random() < out_stall)
            ctx.set(dut.o.ready, ready)
            _, _, valid, payload = await ctx.tick().sample(dut.o.valid, dut.o.payload)
            state["cycle"] += 1
            if valid and ready:
                state["cur"].append((int(payload.axis), int(payload.index), int(payload.pos), int(payload.window)))
                if payload.last:
                    res.frames.append(state["cur"])
                    state["cur"] = []

    async def waiter(ctx: object) -> None:
        quiet = 0
        while quiet < 4 + drain_cycles:
            await ctx.tick()
            quiet = quiet + 1 if state["fed"] and not ctx.get(dut.busy) else 0
        errs = ctx.get(dut.errors)
        res.errors = {name: int(getattr(errs, name)) for name in ErrorLayout.members}

    sim = Simulator(dut)
    sim.add_clock(1e-8)
    sim.add_testbench(feeder)
    sim.add_testbench(collector, background=True)
    sim.add_testbench(waiter)
    sim.run()
    res.cycles = state["cycle"]
    if state["cur"]:
        res.frames.append(state["cur"])  # a partial frame: the caller's order check reports it
    return res


def simulate_windows(frame: np.ndarray, cfg: model.Config, windows: Sequence[spec.Window] | None = None,
                     taps: int = 15, *, units: int | None = None, **kw: object) -> tuple[model.Positions, ...]:
    """One frame through the pipeline measured in ``windows`` (default: the whole frame); one
    :class:`~plazer.model.Positions` per window that is on (raises if the pipeline emitted anything else).
    The build is ``max_width`` x ``max_height`` (default: the frame, at least 8x8) with ``units`` window units
    (default: :data:`plazer.spec.DEFAULT_WINDOWS`, or more if more windows are given)."""
    h, w = frame.shape[:2]
    wins = [spec.Window.full(w, h)] if windows is None else list(windows)
    kw.setdefault("max_width", max(w, 8))
    kw.setdefault("max_height", max(h, 8))
    units = max(spec.DEFAULT_WINDOWS, len(wins)) if units is None else units
    geometry = spec.Geometry(kw["max_width"], kw["max_height"])
    cv = config_value(cfg, w, h, taps, windows=wins, units=units, geometry=geometry)
    r = simulate([SetConfig(cv), *frame_pixels(frame)], taps=taps, windows=units, **kw)
    if len(r.frames) != 1:
        raise AssertionError(f"expected one frame of results, got {len(r.frames)}; errors {r.errors}")
    return results_to_windows(r.frames[0], wins, geometry.pos_frac_bits)


def simulate_frame(frame: np.ndarray, cfg: model.Config, taps: int = 15, **kw: object) -> model.Positions:
    """One frame through the pipeline, the whole frame as the one window; its positions."""
    (whole,) = simulate_windows(frame, cfg, None, taps, **kw)
    return model.Positions(whole.columns, whole.rows, whole.frac_bits)


_ = spec


def run_stage(
    dut: object,
    inputs: list,
    *,
    config: dict | None = None,
    gap: float = 0.0,
    seed: int = 0,
    flush: int = 64,
) -> list:
    """Run an always-ready stage: feed payload dicts (one per clock, random bubbles with probability ``gap``)
    and return the payloads of every valid output beat, as Python values (``View`` fields read out)."""
    rng = random.Random(seed)
    out: list = []
    done = {"fed": False}

    async def feeder(ctx: object) -> None:
        if config is not None:
            ctx.set(dut.config, config)
        for p in inputs:
            while gap and rng.random() < gap:
                await ctx.tick()
            await put(ctx, dut.i, p)
        await ctx.tick().repeat(flush)
        done["fed"] = True

    async def collector(ctx: object) -> None:
        while True:
            out.append(_pyval(await get(ctx, dut.o)))

    sim = Simulator(dut)
    sim.add_clock(1e-8)
    sim.add_testbench(feeder)
    sim.add_testbench(collector, background=True)
    sim.run()
    return out


def _pyval(v: object) -> object:
    from amaranth.lib import data

    if isinstance(v, data.Const):
        layout = v.shape()
        if isinstance(layout, data.StructLayout):
            return {name: _pyval(v[name]) for name, _ in layout}
        if isinstance(layout, data.ArrayLayout):
            return [_pyval(v[i]) for i in range(layout.length)]
    return int(v)
