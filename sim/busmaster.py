"""Wishbone B4 classic master for Amaranth testbenches: the same transactions the C++ harness makes.

Timing (docs/architecture.md): request signals are set, ``ack``/``err`` are sampled at the clock edge, the
access ends at that edge.  ``stb`` stays high across a burst, so back-to-back writes take one clock each.
Addresses are byte addresses; the bus carries ``addr >> 2``.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["BusError", "read", "write", "write_burst", "idle"]

MAX_WAIT = 64  # clocks a single access may take before the master calls it a hang


class BusError(Exception):
    """The bus did not terminate an access within MAX_WAIT clocks (a hang: never expected)."""


async def _finish(ctx: object, bus: object) -> tuple[int, int]:
    # ``tick().sample`` returns the values at the clock edge, so this works in processes (no settling after
    # ``set``, which is what makes them fast) as well as in testbenches.
    for _ in range(MAX_WAIT):
        _, _, ack, err, data = await ctx.tick().sample(bus.ack, bus.err, bus.dat_r)
        if ack or err:
            return data, err
    raise BusError("no ack/err")


def idle(ctx: object, bus: object) -> None:
    ctx.set(bus.cyc, 0)
    ctx.set(bus.stb, 0)
    ctx.set(bus.we, 0)


async def read(ctx: object, bus: object, addr: int, *, keep: bool = False) -> tuple[int, int]:
    """One read: ``(data, err)``."""
    ctx.set(bus.cyc, 1)
    ctx.set(bus.stb, 1)
    ctx.set(bus.we, 0)
    ctx.set(bus.sel, 0xF)
    ctx.set(bus.adr, addr >> 2)
    res = await _finish(ctx, bus)
    if not keep:
        idle(ctx, bus)
    return res


async def write(ctx: object, bus: object, addr: int, value: int, *, keep: bool = False) -> int:
    """One write; returns ``err``."""
    ctx.set(bus.cyc, 1)
    ctx.set(bus.stb, 1)
    ctx.set(bus.we, 1)
    ctx.set(bus.sel, 0xF)
    ctx.set(bus.adr, addr >> 2)
    ctx.set(bus.dat_w, value & 0xFFFFFFFF)
    _, err = await _finish(ctx, bus)
    if not keep:
        idle(ctx, bus)
    return err


async def write_burst(ctx: object, bus: object, addr: int, values: Iterable[int]) -> None:
    """Back-to-back writes of ``values`` to one address (a FIFO port), ``stb`` held high throughout."""
    ctx.set(bus.cyc, 1)
    ctx.set(bus.stb, 1)
    ctx.set(bus.we, 1)
    ctx.set(bus.sel, 0xF)
    ctx.set(bus.adr, addr >> 2)
    for v in values:
        ctx.set(bus.dat_w, int(v))
        await _finish(ctx, bus)
    idle(ctx, bus)
