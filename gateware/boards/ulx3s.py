"""ULX3S-85F board top: 25 MHz oscillator -> ECP5 PLL -> pipeline clock; the SoC behind the UART bridge on
the FTDI serial port; status LEDs.

LEDs (left to right on the board, ``led`` 0..7): 0 heartbeat (the pipeline clock runs), 1 PLL locked,
2 IRQ line, 3 a good UART frame was executed, 4 a UART frame was rejected, 5 a bus access is in progress.
Activity LEDs are stretched to ~30 ms so single frames are visible.  With a camera: 6 the laser's gate, 7 a
results packet is being sent.
"""

from __future__ import annotations

from collections.abc import Iterator

from amaranth import ClockDomain, DomainRenamer, Elaboratable, Instance, Module, ResetSignal, Signal
from amaranth.build import Attrs
from amaranth.lib import wiring
from amaranth.lib.cdc import ResetSynchronizer

from plazer.sensors import XCLK_HZ

from ..bridges.adapters import TxnToWishbone
from ..bridges.uart import UARTBridge
from ..bus import RegisterSlice
from ..soc import PlazerSoC
from .camera import CameraPins, add_pclk_domain, camera_resource, camera_soc_options

__all__ = ["ULX3STop", "ecp5_pll_params", "ecp5_pll_with_xclk", "DEFAULT_FREQ_MHZ", "DEFAULT_BAUD", "CAMERA_PINS"]

#: The camera on the GPIO header J1 (``gpio`` connector 0: ``N+`` is the header's GPn, ``N-`` its GNn), laid
#: out so an OV7670/OV5640 module's signals sit in pairs (docs/boards.md, "Camera").
CAMERA_PINS = {
    "d0": "0+", "d1": "0-", "d2": "1+", "d3": "1-", "d4": "2+", "d5": "2-", "d6": "3+", "d7": "3-",
    "pclk": "4+", "href": "4-", "vsync": "5+", "xclk": "5-", "sioc": "6+", "siod": "6-",
    "reset_n": "7+", "pwdn": "7-", "laser": "8+",
}

# A clock the whole SoC meets (docs/boards.md, "Measured here": 124.7-138.2 MHz reached at a 150 MHz target; the
# remaining worst paths are listed there).  `plazer build --freq 150` reports how far a 150 MHz clock is from closing.
DEFAULT_FREQ_MHZ = 100.0
DEFAULT_BAUD = 3_000_000  # the FT231X's top rate; 100 MHz / 3 Mbaud = 33 clocks per bit (1.0 % fast; 50 at 150 MHz)


def _pll_settings(fin_mhz: float) -> Iterator[tuple[int, int, int, float, float]]:
    """Every EHXPLLL divider set (clki, clkfb, clkop, fout, vco) with feedback from CLKOP that the ECP5
    sysCLOCK guide (TN1263) allows: PFD 3.125..400 MHz, VCO 400..800 MHz; in search order."""
    for clki in range(1, 129):
        pfd = fin_mhz / clki
        if not 3.125 <= pfd <= 400:
            continue
        for fb in range(1, 81):
            fout = pfd * fb
            for op in range(1, 129):
                vco = fout * op
                if 400 <= vco <= 800:
                    yield clki, fb, op, fout, vco


def ecp5_pll_params(fin_mhz: float, fout_mhz: float) -> dict:
    """EHXPLLL dividers for ``fout`` from ``fin``, closest match first."""
    best = None
    for clki, fb, op, fout, vco in _pll_settings(fin_mhz):
        err = abs(fout - fout_mhz)
        if best is None or err < best[0] - 1e-9:
            best = (err, dict(clki_div=clki, clkfb_div=fb, clkop_div=op, fout_mhz=fout, fvco_mhz=vco))
    if best is None or best[0] > 0.01 * fout_mhz:
        raise ValueError(f"no ECP5 PLL setting makes {fout_mhz} MHz from {fin_mhz} MHz")
    return best[1]


def ecp5_pll_with_xclk(fin_mhz: float, fout_mhz: float, fxclk_mhz: float) -> dict:
    """:func:`ecp5_pll_params` with a second output (CLKOS) at ``fxclk`` exactly: the camera's XCLK.

    The VCO must then be a multiple of both clocks (600 MHz for 100 or 150 MHz and a 24 MHz XCLK).
    """
    for clki, fb, op, fout, vco in _pll_settings(fin_mhz):
        os_div = round(vco / fxclk_mhz)
        if abs(fout - fout_mhz) <= 1e-6 and 1 <= os_div <= 128 and abs(vco / os_div - fxclk_mhz) < 1e-6:
            return dict(clki_div=clki, clkfb_div=fb, clkop_div=op, fout_mhz=fout, fvco_mhz=vco,
                        clkos_div=os_div, fxclk_mhz=vco / os_div)
    raise ValueError(f"no ECP5 PLL setting makes {fout_mhz} MHz and a {fxclk_mhz} MHz camera clock from "
                     f"{fin_mhz} MHz")


class _Stretch(Elaboratable):
    """Holds ``o`` high for ``2**bits`` cycles after each ``i`` pulse (LED-visible activity)."""

    def __init__(self, bits: int = 22) -> None:
        self.i = Signal()
        self.o = Signal()
        self.bits = bits

    def elaborate(self, platform: object) -> Module:
        m = Module()
        cnt = Signal(self.bits)
        with m.If(self.i):
            m.d.sync += cnt.eq((1 << self.bits) - 1)
        with m.Elif(cnt != 0):
            m.d.sync += cnt.eq(cnt - 1)
        m.d.comb += self.o.eq(cnt != 0)
        return m


class ULX3STop(Elaboratable):
    """The whole ULX3S design; ``platform`` must be an ``amaranth_boards.ulx3s`` platform."""

    def __init__(self, *, taps: int = 15, freq_mhz: float = DEFAULT_FREQ_MHZ, baud: int = DEFAULT_BAUD,
                 uart_timeout_s: float = 5e-3, max_width: int | None = None,
                 max_height: int | None = None, camera: str | None = None) -> None:
        self.taps = taps
        self.camera = camera
        self._xclk = Signal()
        self.freq_mhz = freq_mhz
        self.baud = baud
        self.uart_timeout_s = uart_timeout_s
        soc_kw = {"clk_hz": freq_mhz * 1e6, **(camera_soc_options(camera) if camera else {})}
        if max_width is not None:
            soc_kw["max_width"] = max_width
        if max_height is not None:
            soc_kw["max_height"] = max_height
        self.soc_kw = soc_kw
        if camera is None:
            self.pll = ecp5_pll_params(25.0, freq_mhz)
        else:
            self.pll = ecp5_pll_with_xclk(25.0, freq_mhz, XCLK_HZ / 1e6)

    def _xclk_output(self) -> dict:
        """The PLL's CLKOS as the camera's XCLK (nothing without a camera: the camera-less PLL is unchanged)."""
        if self.camera is None:
            return {}
        div = self.pll["clkos_div"]
        return dict(p_CLKOS_ENABLE="ENABLED", p_CLKOS_DIV=div, p_CLKOS_CPHASE=div - 1, p_CLKOS_FPHASE=0,
                    o_CLKOS=self._xclk, i_ENCLKOS=0, a_FREQUENCY_PIN_CLKOS=f"{self.pll['fxclk_mhz']:g}")

    def elaborate(self, platform: object) -> Module:
        m = Module()
        clk25 = platform.request("clk25")
        pll = self.pll
        m.domains.sync = cd_sync = ClockDomain("sync")
        clk = cd_sync.clk  # the PLL drives the domain's clock net directly, so the constraint finds it
        locked = Signal()
        m.submodules.pll = Instance(
            "EHXPLLL",
            a_FREQUENCY_PIN_CLKI="25",
            a_FREQUENCY_PIN_CLKOP=f"{pll['fout_mhz']:g}",
            a_ICP_CURRENT="12",
            a_LPF_RESISTOR="8",
            a_MFG_ENABLE_FILTEROPAMP="1",
            a_MFG_GMCREF_SEL="2",
            p_PLLRST_ENA="DISABLED",
            p_INTFB_WAKE="DISABLED",
            p_STDBY_ENABLE="DISABLED",
            p_DPHASE_SOURCE="DISABLED",
            p_OUTDIVIDER_MUXA="DIVA",
            p_OUTDIVIDER_MUXB="DIVB",
            p_OUTDIVIDER_MUXC="DIVC",
            p_OUTDIVIDER_MUXD="DIVD",
            p_CLKI_DIV=pll["clki_div"],
            p_CLKOP_ENABLE="ENABLED",
            p_CLKOP_DIV=pll["clkop_div"],
            p_CLKOP_CPHASE=pll["clkop_div"] - 1,
            p_CLKOP_FPHASE=0,
            **self._xclk_output(),
            p_FEEDBK_PATH="CLKOP",
            p_CLKFB_DIV=pll["clkfb_div"],
            i_RST=0,
            i_STDBY=0,
            i_CLKI=clk25.i,
            o_CLKOP=clk,
            i_CLKFB=clk,
            i_PHASESEL0=0,
            i_PHASESEL1=0,
            i_PHASEDIR=1,
            i_PHASESTEP=1,
            i_PHASELOADREG=1,
            i_PLLWAKESYNC=0,
            i_ENCLKOP=0,
            o_LOCK=locked,
        )
        m.submodules.rst = ResetSynchronizer(~locked, domain="sync")
        platform.add_clock_constraint(clk, pll["fout_mhz"] * 1e6)

        # The SoC runs on the same clock in a domain of its own, whose reset is one flip-flop: the PLL-lock
        # reset or a soft reset (CTRL.SOFT_RESET), a clock later.  Each SoC flip-flop then sees a single
        # reset net instead of a gate over two (see PlazerSoC's soft_reset_port); the bridge and its adapter
        # stay in ``sync`` and are not reset by a soft reset, so the write that asked for it is answered.
        m.domains.soc = cd_soc = ClockDomain("soc")
        soc = PlazerSoC(taps=self.taps, soft_reset_port=True, registered_bus=True, **self.soc_kw)
        soc_rst = Signal(init=1, reset_less=True)
        m.d.sync += soc_rst.eq(ResetSignal("sync") | soc.soft_reset)
        m.d.comb += [cd_soc.clk.eq(clk), cd_soc.rst.eq(soc_rst)]
        m.submodules.soc = DomainRenamer("soc")(soc)
        m.submodules.bridge = bridge = UARTBridge(clk_freq=pll["fout_mhz"] * 1e6, baud=self.baud,
                                                  timeout_s=self.uart_timeout_s, packets=self.camera is not None)
        if self.camera is not None:
            platform.add_resources([camera_resource(CAMERA_PINS, ("gpio", 0), Attrs(IO_TYPE="LVCMOS33"))])
            add_pclk_domain(m)
            m.submodules.camera = cam = CameraPins(self.camera, soc, domain="soc")
            m.d.comb += cam.xclk.eq(self._xclk)
            wiring.connect(m, soc.packets, bridge.packets)
        m.submodules.adapter = adapter = TxnToWishbone(soc.addr_width)
        wiring.connect(m, bridge.bus, adapter.txn)
        # flip-flops between the adapter and the SoC's decode: the placer may put them far apart (a camera
        # build's longest path was the write data's route into the CSR bank's value checks)
        m.submodules.bus_slice = bus_slice = RegisterSlice(soc.addr_width)
        wiring.connect(m, adapter.bus, bus_slice.i)
        wiring.connect(m, bus_slice.o, soc.bus)

        uart = platform.request("uart", 0)
        m.d.comb += [bridge.rx.eq(uart.rx.i), uart.tx.o.eq(bridge.tx)]

        leds = [platform.request("led", i) for i in range(6)]
        beat = Signal(27)
        m.d.sync += beat.eq(beat + 1)
        stretch = {}
        activity = [("ok", bridge.frame_ok), ("bad", bridge.frame_bad), ("bus", adapter.bus.cyc)]
        if self.camera is not None:
            activity.append(("packets", soc.packets.valid))
        for name, src in activity:
            s = stretch[name] = _Stretch()
            m.submodules[f"stretch_{name}"] = s
            m.d.comb += s.i.eq(src)
        m.d.comb += [
            leds[0].o.eq(beat[-1]),
            leds[1].o.eq(locked),
            leds[2].o.eq(soc.irq),
            leds[3].o.eq(stretch["ok"].o),
            leds[4].o.eq(stretch["bad"].o),
            leds[5].o.eq(stretch["bus"].o),
        ]
        if self.camera is not None:
            leds_cam = [platform.request("led", i) for i in (6, 7)]
            m.d.comb += [leds_cam[0].o.eq(soc.laser), leds_cam[1].o.eq(stretch["packets"].o)]
        return m
