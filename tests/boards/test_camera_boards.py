"""Board tops with a camera: pins, clocks and constraints of the generated build files, the XCLK PLL, the
shared transmit line (replies and packets never interleaved inside a message).

The place and route of the camera builds is long: it is the slow test here and the nox session
``camera_bitstream``.
"""

from __future__ import annotations

import json
import os
import random
import re
from pathlib import Path

import pytest
from amaranth.sim import Simulator
from plazer.gateware.boards import de1soc as de1_top
from plazer.gateware.boards.ulx3s import CAMERA_PINS, ULX3STop, ecp5_pll_with_xclk
from plazer.gateware.bridges.txmux import TxMerge

from plazer import sensors
from plazer.build import de1soc
from plazer.cli import main

GPIO0 = {  # amaranth-boards' ULX3S gpio connector 0: header pin -> FPGA ball
    "0+": "B11", "0-": "C11", "1+": "A10", "1-": "A11", "2+": "A9", "2-": "B10", "3+": "B9", "3-": "C10",
    "4+": "A7", "4-": "A8", "5+": "C8", "5-": "B8", "6+": "C6", "6-": "C7", "7+": "A6", "7-": "B6", "8+": "A4",
}


@pytest.mark.parametrize("mhz", [150.0, 100.0])
def test_xclk_pll_gives_24_mhz_exactly_next_to_the_pipeline_clock(mhz: float) -> None:
    p = ecp5_pll_with_xclk(25.0, mhz, 24.0)
    assert p["fout_mhz"] == pytest.approx(mhz) and p["fxclk_mhz"] == pytest.approx(24.0)
    assert 400 <= p["fvco_mhz"] <= 800
    assert p["fvco_mhz"] == pytest.approx(mhz * p["clkop_div"]) == pytest.approx(24.0 * p["clkos_div"])


def test_xclk_pll_refuses_a_clock_pair_no_vco_makes() -> None:
    with pytest.raises(ValueError, match="camera clock"):
        ecp5_pll_with_xclk(25.0, 101.0, 24.0)


def _ulx3s_files(tmp_path: Path, camera: str | None) -> tuple[str, str]:
    from plazer.build.ulx3s import ulx3s_platform

    os.environ.setdefault("OPENFPGALOADER", "true")
    plan = ulx3s_platform().build(ULX3STop(taps=3, max_width=32, max_height=16, camera=camera), name="t",
                                  build_dir=str(tmp_path), do_build=False, do_program=False)
    plan.extract(str(tmp_path))
    return (tmp_path / "t.lpf").read_text(), (tmp_path / "t.il").read_text()


@pytest.mark.parametrize("camera", ["ov7670", "ov5640"])
def test_ulx3s_camera_build_places_the_pins_and_constrains_pclk(tmp_path: Path, camera: str) -> None:
    lpf, il = _ulx3s_files(tmp_path, camera)
    for i in range(8):
        assert f'LOCATE COMP "camera_0__data__io[{i}]" SITE "{GPIO0[CAMERA_PINS[f"d{i}"]]}"' in lpf
    for name in ("pclk", "href", "vsync", "xclk", "sioc", "siod", "reset", "pwdn", "laser"):
        ball = GPIO0[CAMERA_PINS["reset_n" if name == "reset" else name]]
        assert f'LOCATE COMP "camera_0__{name}__io" SITE "{ball}"' in lpf
    fastest = max(m.pclk_hz for m in sensors.sensor(camera).modes.values())
    assert re.search(rf'FREQUENCY NET "[^"]*camera_0__pclk__i" {fastest:.1f} HZ', lpf)
    assert re.search(r'FREQUENCY NET "[^"]*" 100000000\.0 HZ', lpf)  # the pipeline clock as without camera
    assert "CLKOS_DIV" in il and "ENCLKOS" in il  # XCLK from the PLL
    assert 'IO_TYPE=LVCMOS33' in lpf


def test_ulx3s_build_without_camera_is_unchanged(tmp_path: Path) -> None:
    lpf, il = _ulx3s_files(tmp_path, None)
    assert "camera" not in lpf and "CLKOS_DIV" not in il and "merge" not in il


def test_de1soc_camera_project_pins_clocks_and_lint(tmp_path: Path) -> None:
    info = de1soc.emit(taps=3, build_dir=str(tmp_path), camera="ov7670")
    qsf = Path(info["qsf"]).read_text()
    for name in ("pclk", "href", "vsync", "xclk", "sioc", "siod", "laser"):
        assert re.search(rf'set_location_assignment -to "camera_0__{name}__io" PIN_\w+', qsf), name
    assert re.search(r'set_location_assignment -to "camera_tx_0__io" PIN_\w+', qsf)
    sdc = Path(info["sdc"]).read_text()
    pclk = sensors.OV7670.default_mode.pclk_hz * de1_top.CAMERA_XCLK_MHZ * 1e6 / sensors.XCLK_HZ
    m = re.search(r'create_clock -name "camera_0__pclk__i" -period ([0-9.]+)', sdc)
    assert m and float(m.group(1)) == pytest.approx(1e9 / pclk)
    assert "set_clock_groups -asynchronous" in sdc
    lint = de1soc.lint(info)
    assert lint["ok"], lint["bad"]


def _run(dut: object, bench: object, *, until: int = 200_000) -> None:
    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run_until(until * 1e-6)


def test_tx_merge_sends_replies_and_packets_whole_under_stalls() -> None:
    rng = random.Random(3)
    replies = [[0x5A, *(rng.randrange(256) for _ in range(rng.randrange(1, 6)))] for _ in range(12)]
    packets = [[0xD5, 0x4C, *(rng.randrange(256) for _ in range(rng.randrange(1, 20)))] for _ in range(8)]
    dut = TxMerge()
    out: list[int] = []
    total = sum(map(len, replies)) + sum(map(len, packets))

    async def bench(ctx: object) -> None:
        rq = [(b, i == len(r) - 1) for r in replies for i, b in enumerate(r)]
        pq = [(b, i == len(p) - 1) for p in packets for i, b in enumerate(p)]
        while len(out) < total:
            if rq and rng.random() < 0.5:
                ctx.set(dut.reply.valid, 1)
                ctx.set(dut.reply.payload, rq[0][0])
                ctx.set(dut.reply_end, rq[0][1])
            else:
                ctx.set(dut.reply.valid, 0)
            if pq and rng.random() < 0.6:
                ctx.set(dut.packet.valid, 1)
                ctx.set(dut.packet.payload, {"data": pq[0][0], "last": pq[0][1]})
            else:
                ctx.set(dut.packet.valid, 0)
            ctx.set(dut.o.ready, rng.random() < 0.7)
            _, _, o_valid, o_ready, o_data, r_ok, p_ok = await ctx.tick().sample(
                dut.o.valid, dut.o.ready, dut.o.payload,
                dut.reply.valid & dut.reply.ready, dut.packet.valid & dut.packet.ready)
            if o_valid and o_ready:
                out.append(o_data)
            if r_ok:
                rq.pop(0)
            if p_ok:
                pq.pop(0)

    _run(dut, bench)
    # every message comes out whole: cut the stream by first bytes and compare with what was sent, in order
    got_r, got_p, i = [], [], 0
    while i < len(out):
        if out[i] == 0x5A:
            n = len(replies[len(got_r)])
            got_r.append(out[i:i + n])
        else:
            n = len(packets[len(got_p)])
            got_p.append(out[i:i + n])
        i += n
    assert got_r == replies and got_p == packets


def test_build_cli_refuses_an_unknown_camera(capsys: pytest.CaptureFixture) -> None:
    assert main(["build", "--board", "ulx3s-85f", "--camera", "ov2640"]) == 2
    assert "ov2640" in capsys.readouterr().err


def test_pclk_domain_is_found_in_the_nextpnr_report_by_its_constraint(tmp_path: Path) -> None:
    from plazer.build.ulx3s import _pclk_timing

    rep = tmp_path / "report.json"
    rep.write_text(json.dumps({"fmax": {
        "clk25_0__io": {"achieved": 300.0, "constraint": 25.0},
        "pin_camera_0__pclk.camera_0__pclk__i": {"achieved": 20.5, "constraint": 24.0},
        "stretch_bus.clk": {"achieved": 105.0, "constraint": 100.0},
    }}))
    r = _pclk_timing(str(rep), 24.0)
    assert r == {"pclk_net": "pin_camera_0__pclk.camera_0__pclk__i", "pclk_fmax_mhz": 20.5,
                 "pclk_target_mhz": 24.0, "pclk_timing_met": False}
    with pytest.raises(RuntimeError, match="84 MHz PCLK"):
        _pclk_timing(str(rep), 84.0)
