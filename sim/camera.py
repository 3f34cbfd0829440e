"""A sensor on a camera build of the SoC in Amaranth's simulator: DVP frames in, SCCB answered, packets out.

:class:`SimulatedCamera` attaches to the simulator of a :class:`~plazer.gateware.soc.PlazerSoC` built with a
camera (``AmaranthTransport(camera=...)``).  It adds the sensor's PCLK as a clock of its own and three
processes: the sensor plays the frames it was shown (:meth:`SimulatedCamera.show`) with the mode's line and
frame timing (:func:`plazer.sim.sensor.waveform`) and keeps its pins idle in between; the SCCB side is
:class:`~plazer.sim.sccb.SCCBSlave`, fed the two wires every pipeline clock, so the host's ID check and
init table (:func:`plazer.sensors.configure` over :meth:`plazer.device.Device.sccb`) run through the
SoC's registers and its SCCB master bit by bit; and every packet byte the SoC sends is kept (:attr:`packets`).

The simulator only runs while the host waits on a bus operation (:mod:`plazer.sim.amaranth_soc`), so the
sensor's time passes with the host's polling, as a real sensor's passes while a host is busy elsewhere.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator

import numpy as np

from plazer.sensors import SensorTiming

from .sccb import SCCBSlave
from .sensor import waveform

__all__ = ["SimulatedCamera"]


class SimulatedCamera:
    """One sensor: ``slave`` answers its SCCB, ``timing`` shapes its frames, ``pclk_ns`` is its PCLK period."""

    def __init__(self, slave: SCCBSlave, timing: SensorTiming, *, pclk_ns: float = 10.0,
                 stream: Iterator[np.ndarray] | None = None) -> None:
        """``stream``: frames the sensor sends whenever none was shown (a sensor streams all the time)."""
        self.slave, self.timing, self.pclk_ns = slave, timing, pclk_ns
        self.stream = stream
        self.queue: deque[np.ndarray] = deque()
        self.packets = bytearray()
        self.link_ready = True  # the packet output's ready (False: a link that takes nothing)
        self.played = 0  # frames whose last PCLK has been sent
        self.laser_lit: list[bool] = []  # the laser pin at each played frame's first pixel

    def show(self, frame_bytes: np.ndarray) -> None:
        """Queue one frame (a row of sensor bytes per line) for the sensor to send after those before it."""
        self.queue.append(np.asarray(frame_bytes, dtype=np.uint8))

    def attach(self, sim: object, soc: object, *, packets: bool = True) -> None:
        """Add the PCLK and the processes to ``sim`` (the simulator of a design holding ``soc``);
        ``packets``: keep the packet bytes here (else the design takes them, a board's serial link)."""
        sim.add_clock(self.pclk_ns * 1e-9, domain="pclk")
        sim.add_process(self._sensor(soc))
        sim.add_process(self._sccb(soc))
        if packets:
            sim.add_process(self._packets(soc))

    def _sensor(self, soc: object) -> object:
        pads = soc.dvp

        async def sensor(ctx: object) -> None:
            while True:
                if not self.queue and self.stream is not None:
                    self.queue.append(next(self.stream))
                if not self.queue:
                    await ctx.tick("pclk")
                    continue
                frame = self.queue.popleft()
                first = True
                for vsync, href, byte in waveform(self.timing, frame):
                    ctx.set(pads.vsync, vsync)
                    ctx.set(pads.href, href)
                    ctx.set(pads.data, byte)
                    _, _, laser = await ctx.tick("pclk").sample(soc.laser)
                    if href and first:
                        self.laser_lit.append(bool(laser))
                        first = False
                ctx.set(pads.href, 0)
                self.played += 1

        return sensor

    def _sccb(self, soc: object) -> object:
        pads, slave = soc.sccb, self.slave

        async def sccb(ctx: object) -> None:
            # The sensor model works on edges, so it is fed only when the master moves a wire (and once more
            # when it moved SDA itself, as the next clock would): not every clock, which is most of the time.
            pull = False
            scl_oe = sda_oe = 0
            while True:
                sda = not (sda_oe or pull)
                new = slave.step(not scl_oe, sda)
                if new != pull:
                    pull = new
                    slave.step(not scl_oe, not (sda_oe or pull))
                ctx.set(pads.sda_i, int(not (sda_oe or pull)))
                scl_oe, sda_oe = await ctx.changed(pads.scl_oe, pads.sda_oe)

        return sccb

    def _packets(self, soc: object) -> object:
        out = soc.packets

        async def packets(ctx: object) -> None:
            while True:
                ready = self.link_ready
                ctx.set(out.ready, ready)
                _, _, valid, payload = await ctx.tick().sample(out.valid, out.payload)
                if valid and ready:
                    self.packets.append(payload.data)

        return packets
