"""A sensor on the compiled camera SoC: the board's design in Verilator, configured through its registers.

:class:`VerilatorCamera` is what ``plazer live --device verilator`` runs: the register-bank SoC of a camera
build (:class:`~plazer.gateware.soc.PlazerSoC` with ``camera=True`` and a packet output, built at the sensor
mode's frame size) behind :class:`~plazer.sim.verilator_soc.VerilatorTransport`, on two unrelated clocks
(the 150 MHz pipeline clock and the sensor's PCLK).  Its sensor side is

- the SCCB register file (:class:`~plazer.sim.sccb.SCCBSlave`) on the SCCB master's wires, which the C
  harness calls whenever the master moves one, so :meth:`plazer.device.Device.start_live` checks the
  product ID and runs the mode's table through SCCB_CMD and SCCB_STATUS bit by bit, as on a board;
- the DVP pins, played from a queue of PCLKs (:meth:`play`: a frame's bytes with the mode's line and frame
  timing, :func:`plazer.sim.sensor.waveform_arrays`), idle once the queue runs dry;
- the packet output, whose bytes the harness keeps (:meth:`read`), and the laser pin, sampled at each
  frame's first HREF (:meth:`laser_lit`).

Simulated time passes only inside the harness's calls, so a frame takes exactly its PCLKs however long the
host spends between frames.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence

import numpy as np

from plazer import model, spec
from plazer.device import Device
from plazer.sensors import Sensor, SensorMode, SensorTiming

from .sccb import SCCBSlave
from .sensor import waveform_arrays
from .verilator_soc import SCCB_FN, VerilatorTransport

__all__ = ["VerilatorCamera"]

_U8P = ctypes.POINTER(ctypes.c_uint8)


class VerilatorCamera:
    """The camera SoC and one sensor: ``slave`` answers its SCCB (None: the sensor's own register file),
    ``pclk_ns`` is its PCLK period; the SoC is built for ``max_width`` x ``max_height`` frames, ``taps`` and
    ``windows``, with a background store when ``background``."""

    def __init__(self, sensor: Sensor, *, taps: int = spec.MAX_TAPS, max_width: int, max_height: int,
                 windows: int = spec.DEFAULT_WINDOWS, background: bool = False, pclk_ns: float,
                 slave: SCCBSlave | None = None, progress: bool = False) -> None:
        self.sensor = sensor
        self.slave = slave if slave is not None else SCCBSlave(sensor)
        self.geometry = spec.Geometry(max_width, max_height)
        self.transport = VerilatorTransport(taps=taps, max_width=max_width, max_height=max_height, windows=windows,
                                            camera=True, background=background, pclk_ns=pclk_ns,
                                            progress=progress)
        self.device = Device(self.transport)
        self._dll, self._h = self.transport._dll, self.transport._h
        step = self.slave.step
        # kept on the instance: the harness holds only the C pointer
        self._sccb = SCCB_FN(lambda ctx, scl, sda: int(step(bool(scl), bool(sda))))
        self._dll.plazer_sim_camera_sccb(self._h, self._sccb, None)
        self._link = True

    def start(self, mode: SensorMode, config: model.Config, windows: Sequence[spec.Window],
              laser: spec.LaserMode) -> tuple[model.Config, int]:
        """Probe the SoC, configure the sensor over SCCB and the pipeline, start the camera streaming
        (:meth:`plazer.device.Device.start_live`); the configuration the device runs and the number of sensor
        registers written."""
        writes = self.device.start_live(self.sensor, mode, config, windows=windows, laser=laser)
        return self.device.config, writes

    def play(self, timing: SensorTiming, frame_bytes: np.ndarray) -> None:
        """The sensor sends one frame (a row of bytes per line; none: a VSYNC and the blanking only) and the
        SoC runs until its last PCLK."""
        v, h, d = (np.ascontiguousarray(a) for a in waveform_arrays(timing, frame_bytes))
        self._dll.plazer_sim_camera_show(self._h, v.ctypes.data_as(_U8P), h.ctypes.data_as(_U8P),
                                         d.ctypes.data_as(_U8P), len(v))
        self._dll.plazer_sim_camera_play(self._h)

    def idle(self, clocks: int) -> None:
        """``clocks`` pipeline clocks with the sensor's pins idle."""
        self.transport.tick(clocks)

    def read(self) -> bytes:
        """The packet bytes the SoC has sent since the last call."""
        return self._take(self._dll.plazer_sim_camera_packets)

    def laser_lit(self) -> list[bool]:
        """The laser pin at the first HREF of each frame played since the last call."""
        return [bool(b) for b in self._take(self._dll.plazer_sim_camera_lit)]

    def _take(self, fn: object) -> bytes:
        out = bytearray()
        buf = (ctypes.c_uint8 * 65536)()
        while True:
            n = fn(self._h, buf, len(buf))
            out += bytes(buf[:n])
            if n < len(buf):
                return bytes(out)

    @property
    def link_ready(self) -> bool:
        """The packet output's ready; False is a link that takes nothing (the SoC then skips whole packets,
        never frames)."""
        return self._link

    @link_ready.setter
    def link_ready(self, ready: bool) -> None:
        self._link = bool(ready)
        self._dll.plazer_sim_camera_link(self._h, int(ready))

    def status(self) -> dict:
        """The camera input's counters and errors (:meth:`plazer.device.Device.camera_status`), and the
        clocks and PCLKs simulated."""
        return {**self.device.camera_status(), "clocks": self.transport.cycles,
                "pclks": self._dll.plazer_sim_camera_pclks(self._h)}

    def close(self) -> None:
        self.transport.close()
