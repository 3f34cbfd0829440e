"""DE1-SoC (Cyclone V 5CSEMA5F31C6) board top: the SoC on the HPS lightweight HPS-to-FPGA bridge, IRQ to the GIC.

The bridge is attached without Platform Designer by instantiating Quartus's HPS interface atoms directly
(``cyclonev_hps_interface_*``), as other Amaranth Cyclone V designs do; port lists are Quartus's own
(``cyclonev_components`` declarations).  The design is clocked by the board's 50 MHz oscillator, which also
clocks the bridge's FPGA side (the atom crosses to the HPS clock itself).  Reset is the HPS's ``h2f_rst_n``.

Seen from the ARM: the SoC's address space (16 KiB in the default build) at 0xFF200000 (lightweight bridge
base) and its IRQ on ``f2h_irq0[0]`` = GIC SPI 40 (interrupt ID 72).  Quartus is not installable here, so
the project is emitted
(``do_build=False``) and checked (device, pins, clocks, Verilator lint of the generated Verilog), not fitted.
"""

from __future__ import annotations

from amaranth import Cat, ClockDomain, ClockSignal, Const, Elaboratable, Instance, Module, Signal
from amaranth.build import Attrs, Pins, Resource
from amaranth.lib import wiring
from amaranth.lib.cdc import ResetSynchronizer

from ..bridges.adapters import TxnToWishbone
from ..bridges.axi3 import AXI3ToTxn
from ..bridges.uart import UARTTx, divisor_for
from ..soc import PlazerSoC
from .camera import CameraPins, add_pclk_domain, camera_resource, camera_soc_options

__all__ = ["DE1SoCTop", "LW_BRIDGE_BASE", "IRQ_SPI", "DEVICE", "CLOCK_MHZ", "LW_PORTS", "HPS_PARTITION_ENTITY",
           "CAMERA_PINS", "CAMERA_TX_PIN", "CAMERA_BAUD", "CAMERA_XCLK_MHZ"]

LW_BRIDGE_BASE = 0xFF200000
IRQ_SPI = 40  # f2h_irq0[0]: GIC interrupt ID 72 = SPI 40
DEVICE = "5CSEMA5F31C6"
CLOCK_MHZ = 50.0

#: The camera on GPIO 0 (JP1), by header pin number (pins 11/12 are 5 V/GND, 29/30 3.3 V/GND).
CAMERA_PINS = {
    "d0": "1", "d1": "2", "d2": "3", "d3": "4", "d4": "5", "d5": "6", "d6": "7", "d7": "8",
    "pclk": "9", "href": "10", "vsync": "13", "xclk": "14", "sioc": "15", "siod": "16",
    "reset_n": "17", "pwdn": "18", "laser": "19",
}
CAMERA_TX_PIN = "20"
CAMERA_BAUD = 2_000_000  # 50 MHz / 25: exact
CAMERA_XCLK_MHZ = CLOCK_MHZ / 2  # 25 MHz, inside both sensors' XCLK range; PCLK and frame rate scale by 25/24
HPS_PARTITION_ENTITY = "plazer_hps_dummy_partition"

# The lightweight bridge atom's AXI3 ports (Quartus: 21-bit address, 32-bit data, 12-bit IDs).
LW_PORTS = [
    ("o", "awid", 12), ("o", "awaddr", 21), ("o", "awlen", 4), ("o", "awsize", 3), ("o", "awburst", 2),
    ("o", "awlock", 2), ("o", "awcache", 4), ("o", "awprot", 3), ("o", "awvalid", 1), ("i", "awready", 1),
    ("o", "wid", 12), ("o", "wdata", 32), ("o", "wstrb", 4), ("o", "wlast", 1), ("o", "wvalid", 1),
    ("i", "wready", 1), ("i", "bid", 12), ("i", "bresp", 2), ("i", "bvalid", 1), ("o", "bready", 1),
    ("o", "arid", 12), ("o", "araddr", 21), ("o", "arlen", 4), ("o", "arsize", 3), ("o", "arburst", 2),
    ("o", "arlock", 2), ("o", "arcache", 4), ("o", "arprot", 3), ("o", "arvalid", 1), ("i", "arready", 1),
    ("i", "rid", 12), ("i", "rdata", 32), ("i", "rresp", 2), ("i", "rlast", 1), ("i", "rvalid", 1),
    ("o", "rready", 1),
]


class DE1SoCTop(Elaboratable):
    def __init__(self, *, taps: int = 15, slverr: bool = False, max_width: int | None = None,
                 max_height: int | None = None, camera: str | None = None) -> None:
        self.taps = taps
        self.camera = camera
        self.slverr = slverr
        self.soc_kw = {"clk_hz": CLOCK_MHZ * 1e6, **(camera_soc_options(camera) if camera else {})}
        self.soc_kw |= {k: v for k, v in (("max_width", max_width), ("max_height", max_height)) if v is not None}

    def elaborate(self, platform: object) -> Module:
        m = Module()
        clk50 = platform.request("clk50", 0)
        m.domains.sync = ClockDomain("sync")
        m.d.comb += ClockSignal("sync").eq(clk50.i)

        # HPS resets: h2f_rst_n holds the SoC in reset until the HPS is up; no reset requests to the HPS.
        h2f_rst_n = Signal()
        m.submodules.hps_clocks_resets = Instance(
            "cyclonev_hps_interface_clocks_resets",
            i_f2h_pending_rst_ack=1, i_f2h_warm_rst_req_n=1, i_f2h_dbg_rst_req_n=1, i_f2h_cold_rst_req_n=1,
            o_h2f_rst_n=h2f_rst_n,
        )
        m.submodules.rst = ResetSynchronizer(~h2f_rst_n, domain="sync")

        m.submodules.axi = axi = AXI3ToTxn(addr_width=21, id_width=12, slverr=self.slverr)
        ports = [("i", "clk", ClockSignal("sync"))]
        for direction, name, _width in LW_PORTS:
            # the atom's outputs are the master's signals, i.e. our slave port's inputs
            ports.append((direction, name, getattr(axi.axi, name)))
        m.submodules.hps_lw_bridge = Instance("cyclonev_hps_interface_hps2fpga_light_weight", *ports)
        # The full-width bridges are unused but, as Platform Designer does, instantiated as such.
        m.submodules.hps_h2f_unused = Instance("cyclonev_hps_interface_hps2fpga",
                                               i_port_size_config=Const(3, 2))
        m.submodules.hps_f2h_unused = Instance("cyclonev_hps_interface_fpga2hps",
                                               i_port_size_config=Const(3, 2))

        m.submodules.soc = soc = PlazerSoC(taps=self.taps, **self.soc_kw)
        m.submodules.adapter = adapter = TxnToWishbone(soc.addr_width)
        wiring.connect(m, axi.txn, adapter.txn)
        wiring.connect(m, adapter.bus, soc.bus)

        m.submodules.hps_interrupts = Instance("cyclonev_hps_interface_interrupts",
                                               i_irq=Cat(soc.irq, Const(0, 63)))
        # An entity the qsf's hps_partition assignment can point at (see emit()).
        m.submodules.hps_dummy = Instance(HPS_PARTITION_ENTITY)
        platform.add_file(f"{HPS_PARTITION_ENTITY}.v", f"module {HPS_PARTITION_ENTITY}(); endmodule\n")

        if self.camera is not None:
            self._camera(m, platform, soc)

        # LEDR0 heartbeat, LEDR1 IRQ, LEDR2 bus access (stretched), LEDR9 out of reset
        leds = [platform.request("led", i) for i in (0, 1, 2, 9)]
        beat = Signal(26)
        act = Signal(20)
        m.d.sync += beat.eq(beat + 1)
        with m.If(adapter.bus.cyc):
            m.d.sync += act.eq(~0)
        with m.Elif(act != 0):
            m.d.sync += act.eq(act - 1)
        m.d.comb += [
            leds[0].o.eq(beat[-1]), leds[1].o.eq(soc.irq), leds[2].o.eq(act != 0), leds[3].o.eq(h2f_rst_n),
        ]
        return m

    def _camera(self, m: Module, platform: object, soc: PlazerSoC) -> None:
        """The camera on GPIO 0 (:data:`CAMERA_PINS`), XCLK the 50 MHz clock halved, packets on a serial TX pin.

        The HPS reads each camera frame's results from the windows on the IRQ (the kernel module's ``read()``);
        the packets also leave on a header pin at :data:`CAMERA_BAUD`, so a 3.3 V USB-serial adapter can read
        them with the same host reader as the ULX3S.
        """
        platform.add_resources([
            camera_resource(CAMERA_PINS, ("gpio", 0), Attrs(io_standard="3.3-V LVTTL")),
            Resource("camera_tx", 0, Pins(CAMERA_TX_PIN, dir="o", conn=("gpio", 0)), Attrs(io_standard="3.3-V LVTTL")),
        ])
        xclk = Signal()
        m.d.sync += xclk.eq(~xclk)
        add_pclk_domain(m)
        m.submodules.camera = cam = CameraPins(self.camera, soc, xclk_hz=CAMERA_XCLK_MHZ * 1e6)
        m.submodules.camera_tx = tx = UARTTx(divisor_for(CLOCK_MHZ * 1e6, CAMERA_BAUD))
        m.d.comb += [
            cam.xclk.eq(xclk),
            tx.i.payload.eq(soc.packets.payload.data), tx.i.valid.eq(soc.packets.valid),
            soc.packets.ready.eq(tx.i.ready),
            platform.request("camera_tx", 0).o.eq(tx.tx),
        ]
