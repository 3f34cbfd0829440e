"""A pyserial-compatible port whose far end is the UART bridge gateware running in Amaranth's simulator.

The serial transport is tested by handing it one of these instead of a ``serial.Serial``: every byte the
transport writes is bit-banged onto the bridge's ``rx`` pin at the simulated baud rate, and every byte the
bridge transmits is sampled back off its ``tx`` pin.  The simulation only advances while the host waits in
:meth:`read`, so the host code runs unchanged against the real receiver, CRC checker, executor and bus.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from amaranth import Module
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out
from amaranth.sim import Simulator
from plazer.gateware.bridges.txn import TxnMemory, TxnSignature
from plazer.gateware.bridges.uart import UARTBridge

from .camera import SimulatedCamera
from .sensor import PclkTop

__all__ = ["SimulatedSerialPort", "SoCTarget"]


class SoCTarget(wiring.Component):
    """The PLazeR SoC behind the bridge's Wishbone adapter and the bus register slice, as on the ULX3S (minus
    PLL and pins; its bus registered as there unless ``registered_bus=False``).  ``soc`` is the SoC (its
    camera ports, in a camera build, are the sensor's side)."""

    def __init__(self, **soc_kwargs: object) -> None:
        from plazer.gateware.soc import PlazerSoC

        self.soc = PlazerSoC(**{"registered_bus": True, **soc_kwargs})
        super().__init__({"bus": In(TxnSignature()), "irq": Out(1)})

    def elaborate(self, platform: object) -> Module:
        from plazer.gateware.bridges.adapters import TxnToWishbone
        from plazer.gateware.bus import RegisterSlice

        m = Module()
        m.submodules.soc = soc = self.soc
        m.submodules.adapter = adapter = TxnToWishbone(soc.addr_width)
        m.submodules.bus_slice = bus_slice = RegisterSlice(soc.addr_width)
        wiring.connect(m, wiring.flipped(self.bus), adapter.txn)
        wiring.connect(m, adapter.bus, bus_slice.i)
        wiring.connect(m, bus_slice.o, soc.bus)
        m.d.comb += self.irq.eq(soc.irq)
        return m


class SimulatedSerialPort:
    """``write``/``read``/``reset_input_buffer``/``close`` like ``serial.Serial``, over a simulated bridge.

    ``target`` is any component with a ``bus`` port of :class:`~plazer.gateware.bridges.txn.TxnSignature`
    (slave side); the default is a 256-word :class:`TxnMemory`.  ``divisor`` is clock cycles per bit: small
    values keep the simulation fast, the logic is the same as at 3 Mbaud.  ``timeout`` (seconds of
    *simulated* time, like pyserial's wall-clock ``timeout``) bounds how long :meth:`read` waits for bytes.
    """

    def __init__(self, target: wiring.Component | None = None, *, divisor: int = 8, baud: int = 1_000_000,
                 bridge_timeout_cycles: int = 400, timeout: float = 0.05,
                 extra: Callable[[Simulator], None] | None = None, camera: SimulatedCamera | None = None) -> None:
        """``camera``: ``target`` is a :class:`SoCTarget` of a camera build; that sensor is on its pins and its
        results packets share the line with the bridge's replies (as on the ULX3S)."""
        self.divisor = divisor
        self.baud = baud
        self.clk_freq = divisor * baud
        self.period = 1 / self.clk_freq
        self.timeout = timeout
        self.bridge = UARTBridge(clk_freq=self.clk_freq, baud=baud, timeout_cycles=bridge_timeout_cycles,
                                 packets=camera is not None)
        self.target = target if target is not None else TxnMemory(256)
        m = Module()
        m.submodules.bridge = self.bridge
        m.submodules.target = self.target
        wiring.connect(m, self.bridge.bus, self.target.bus)
        if camera is not None:
            wiring.connect(m, self.target.soc.packets, self.bridge.packets)
        self._to_device: deque[int] = deque()
        self._from_device = bytearray()
        self.framing_errors = 0
        self.bytes_written = 0
        self.sim = Simulator(m if camera is None else PclkTop(m))
        self.sim.add_clock(self.period)
        self.sim.add_testbench(self._drive_rx, background=True)
        self.sim.add_testbench(self._sample_tx, background=True)
        if extra is not None:
            extra(self.sim)
        if camera is not None:
            camera.attach(self.sim, self.target.soc, packets=False)
        self._now = 0.0
        self.is_open = True

    # ------------------------------------------------------------------ simulation processes
    # Both processes wait with ``delay`` rather than counting clock ticks: the simulator then only wakes them
    # at bit boundaries, and bits sampled a quarter clock after an edge are never ambiguous.
    async def _drive_rx(self, ctx: object) -> None:
        rx = self.bridge.rx
        bit_time = self.divisor * self.period
        ctx.set(rx, 1)
        while True:
            if not self._to_device:
                await ctx.delay(bit_time)
                continue
            b = self._to_device.popleft()
            ferr = b & 0x100  # test hook: a byte with bit 8 set is sent with a broken (0) stop bit
            for bit in [0, *((b >> i) & 1 for i in range(8)), 0 if ferr else 1]:
                ctx.set(rx, bit)
                await ctx.delay(bit_time)
            ctx.set(rx, 1)

    async def _sample_tx(self, ctx: object) -> None:
        tx = self.bridge.tx
        bit_time = self.divisor * self.period
        while True:
            await ctx.negedge(tx)
            await ctx.delay(bit_time / 2 + self.period / 4)
            if ctx.get(tx):
                continue  # glitch
            value = 0
            for i in range(8):
                await ctx.delay(bit_time)
                value |= ctx.get(tx) << i
            await ctx.delay(bit_time)
            if not ctx.get(tx):
                self.framing_errors += 1
            self._from_device.append(value)

    # ------------------------------------------------------------------ pyserial-like API
    def run_cycles(self, cycles: int) -> None:
        self._now += cycles * self.period
        self.sim.run_until(self._now)

    def write(self, data: bytes | list[int]) -> int:
        self._to_device.extend(data)
        self.bytes_written += len(data)
        return len(data)

    def flush(self) -> None:
        while self._to_device:
            self.run_cycles(10 * self.divisor)

    @property
    def in_waiting(self) -> int:
        return len(self._from_device)

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes; runs the simulation until they arrived or ``timeout`` of silence passed."""
        quiet = 0.0
        step = 10 * self.divisor  # one byte time
        while len(self._from_device) < size and quiet < self.timeout:
            before = len(self._from_device)
            self.run_cycles(step)
            if len(self._from_device) == before and not self._to_device:
                quiet += step * self.period
            else:
                quiet = 0.0
        out = bytes(self._from_device[:size])
        del self._from_device[:size]
        return out

    def reset_input_buffer(self) -> None:
        self._from_device.clear()

    def close(self) -> None:
        self.is_open = False

    @property
    def sim_time(self) -> float:
        return self._now


def measure_burst(words: int = 1024, divisor: int = 4, window: int = 4) -> dict:
    """Simulated time of a pipelined ``write_burst`` against the ideal line time of the bytes it sent.

    A ratio near 1 means the bridge gateware keeps up with the UART: the line, not the logic, is the limit.
    """
    from plazer import protocol as P
    from plazer.transports.serial import SerialTransport

    port = SimulatedSerialPort(TxnMemory(64), divisor=divisor, timeout=0.0005)
    t = SerialTransport(port, window=window)
    t0, b0 = port.sim_time, port.bytes_written
    t.write_burst(0x0, list(range(words)))
    elapsed = port.sim_time - t0
    sent = port.bytes_written - b0
    bit = divisor / port.clk_freq
    ideal = (sent + P.response_bytes(P.Cmd.WRITE_FIXED, 1)) * 10 * bit  # + the last acknowledgement
    return {"words": words, "divisor": divisor, "bytes_sent": sent, "sim_s": elapsed, "line_s": ideal,
            "ratio": elapsed / ideal}


if __name__ == "__main__":  # python -m plazer.sim.serial
    for div in (4, 8):
        print(measure_burst(divisor=div))
