"""``plazer live``'s host side: scene files, windows with their lasers, every output, the status line, Ctrl-C.

The device here is the model behind the packet encoder (``ModelChain``, in place of the simulated camera
SoC): the SoC's camera path is proved bit-exact with the model by ``tests/soc/test_soc_camera.py`` and the
Verilator runs, so these tests cover what the host does with the packets, fast, without a Verilator build.
"""

from __future__ import annotations

import csv
import json
import socket

import numpy as np
import pytest
from plazer.sim import verilator_camera

from plazer import cli, model, packets, spec
from plazer import livesinks as L
from plazer.commands import live as live_command
from plazer.pixelformat import dvp_pixels

CLOCK_HZ = 150e6


class ModelChain:
    """The simulated camera SoC's interface with the model inside: each frame played comes out as its
    packet."""

    plays_before_interrupt: int | None = None

    def __init__(self, sensor: object, *, taps: int, max_width: int, max_height: int, windows: int,
                 pclk_ns: float, background: bool = False, progress: bool = False) -> None:
        self.geometry = spec.Geometry(max_width, max_height)
        self.store = background
        self.kept: np.ndarray | None = None  # the unlit frame in the background store
        self.units = windows
        self.out = bytearray()
        self.frames = 0

    def start(self, mode: object, config: model.Config, windows: tuple,
              laser: spec.LaserMode) -> tuple[model.Config, int]:
        assert len(windows) <= self.units
        self.config, self.fmt, self.swap, self.windows = config, mode.fmt, mode.swap, windows
        self.alternate = laser == spec.LaserMode.ALTERNATE
        assert self.store or not self.alternate
        return config, sum(reg >= 0 for reg, _ in mode.table)

    def play(self, timing: object, data: np.ndarray) -> None:
        if data.size == 0:
            return
        if self.plays_before_interrupt is not None and self.frames == self.plays_before_interrupt:
            raise KeyboardInterrupt
        pixels = dvp_pixels(data, self.fmt, self.swap)
        lit = not (self.alternate and self.frames % 2)  # the strobe: lit first, then every other frame
        subtract = self.alternate and lit and self.kept is not None
        got = model.process_windows(pixels, self.config, self.windows, geometry=self.geometry,
                                    background=self.kept if subtract else None)
        self.kept = pixels if self.alternate and not lit else self.kept
        flags = (packets.FLAG_LASER_LIT if lit else 0) | (packets.FLAG_BACKGROUND_SUBTRACTED if subtract else 0)
        on = [w for w in self.windows if w.on]
        wins = tuple(packets.window_result(n, int(w.axis), (w.x0, w.y0, w.x1, w.y1), p.columns if w.axis & 1
                                           else None, p.rows if w.axis & 2 else None)
                     for n, (w, p) in enumerate(zip(on, got, strict=True)))
        stamp = round((self.frames + 1) * timing.frame_pclks / 24e6 * CLOCK_HZ)  # the OV7670's 24 MHz PCLK
        self.out += packets.encode_packet(packets.ResultsPacket(
            frame=self.frames, timestamp=stamp, errors=0, frac_bits=self.geometry.pos_frac_bits, windows=wins,
            flags=flags))
        self.frames += 1

    def idle(self, clocks: int) -> None:
        pass

    def read(self) -> bytes:
        out, self.out = bytes(self.out), bytearray()
        return out

    def status(self) -> dict:
        return {"packets": self.frames, "dropped": 0, "errors": 0, "clocks": 0, "pclks": 0}

    def close(self) -> None:
        pass


@pytest.fixture
def chain(monkeypatch: pytest.MonkeyPatch) -> type[ModelChain]:
    monkeypatch.setattr(verilator_camera, "VerilatorCamera", ModelChain)
    monkeypatch.setattr(ModelChain, "plays_before_interrupt", None)
    return ModelChain


def lined_images(tmp_path: object, n: int = 2, size: tuple[int, int] = (640, 480)) -> list[str]:
    """Pictures with a horizontal laser line (centred on row 300 + k) and a vertical one (column 100 + k),
    five pixels thick: bright enough after the demo's blur to pass its threshold and minimum weight."""
    import cv2

    paths = []
    for k in range(n):
        img = np.full((size[1], size[0], 3), 20, np.uint8)
        img[298 + k:303 + k, :, 2] = 255  # red, in OpenCV's BGR order
        img[:, 98 + k:103 + k, 2] = 255
        p = tmp_path / f"f{k}.png"
        cv2.imwrite(str(p), img)
        paths.append(str(p))
    return paths


def live(capsys: pytest.CaptureFixture, *argv: str) -> tuple[int, str, str]:
    code = cli.main(["live", "--camera", "ov7670", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_image_files_stream_one_json_line_per_frame_repeating_until_frames(chain: object, tmp_path: object,
                                                                          capsys: pytest.CaptureFixture) -> None:
    imgs = lined_images(tmp_path)
    code, out, err = live(capsys, "--scene", *imgs, "--frames", "3", "--json-lines")
    lines = [json.loads(x) for x in out.splitlines()]
    assert code == 0, err
    assert [x["frame"] for x in lines] == [0, 1, 2] and all(x["bit_exact"] for x in lines)
    # the third frame is the first picture again
    assert lines[2]["ranges_m"] == lines[0]["ranges_m"] and lines[1]["ranges_m"] != lines[0]["ranges_m"]
    assert "range_rel_err_median" not in lines[0]  # no truth for files
    assert all(x["returned"] >= 600 for x in lines)  # the line is ranged across the frame


def test_two_windows_come_back_ranged_each_with_its_laser(chain: object, tmp_path: object,
                                                          capsys: pytest.CaptureFixture) -> None:
    imgs = lined_images(tmp_path, 1)
    code, out, err = live(capsys, "--scene", *imgs, "--frames", "1", "--json-lines",
                          "--window", "0,0,320,480:cols", "--window", "320,0,640,480:cols")
    assert code == 0, err
    line = json.loads(out)
    assert [(w["window"], w["rect"], w["entries"]) for w in line["windows"]] == [
        (0, "0,0,320,480:cols", 320), (1, "320,0,640,480:cols", 320)]
    assert len(line["ranges_m"]) == 640


def test_csv_udp_plot_and_mcap_hold_every_frame(chain: object, tmp_path: object,
                                                capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("mcap_ros2")
    imgs = lined_images(tmp_path)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5)
    port = rx.getsockname()[1]
    code, out, err = live(capsys, "--scene", *imgs, "--frames", "2", "--csv", str(tmp_path / "r.csv"),
                          "--udp", f"127.0.0.1:{port}", "--plot", str(tmp_path / "p.png"),
                          "--mcap", str(tmp_path / "r.mcap"))
    assert code == 0, err
    assert out == ""  # no --json-lines: stdout stays empty
    grams = [json.loads(rx.recv(65536)) for _ in range(2)]
    rx.close()
    assert [g["frame"] for g in grams] == [0, 1]
    with open(tmp_path / "r.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[:3] == ["frame", "time_s", "column"]
    assert [sum(r["frame"] == str(k) for r in rows) for k in (0, 1)] == [640, 640]
    assert [float(r["range_camera_m"]) for r in rows if r["frame"] == "1"] == pytest.approx(
        [np.inf if x is None else x for x in grams[1]["ranges_m"]], rel=1e-5)
    from plazer import imageio

    assert imageio.load_image(tmp_path / "p.png").shape[2] == 3
    from mcap.reader import make_reader

    with open(tmp_path / "r.mcap", "rb") as f:
        topics = [ch.topic for _, ch, _ in make_reader(f).iter_messages()]
    assert len(topics) == 4 and len(set(topics)) == 2
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging file left


def test_ctrl_c_stops_cleanly_with_every_file_whole(chain: type[ModelChain], tmp_path: object,
                                                    capsys: pytest.CaptureFixture,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(chain, "plays_before_interrupt", 2)
    imgs = lined_images(tmp_path)
    code, out, err = live(capsys, "--scene", *imgs, "--frames", "5", "--json-lines", "--csv",
                          str(tmp_path / "r.csv"), "--plot", str(tmp_path / "p.png"))
    assert code == 130 and "stopped by Ctrl-C" in err and "Traceback" not in err
    assert [json.loads(x)["frame"] for x in out.splitlines()] == [0, 1]
    with open(tmp_path / "r.csv", newline="") as f:
        assert {r["frame"] for r in csv.DictReader(f)} == {"0", "1"}
    assert (tmp_path / "p.png").stat().st_size > 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_the_status_line_is_rewritten_on_a_terminal_and_a_line_of_its_own_off_it() -> None:
    from plazer.commands.live import Status

    class Stream(list):
        def __init__(self, tty: bool) -> None:
            super().__init__()
            self.tty = tty

        def isatty(self) -> bool:
            return self.tty

        def write(self, s: str) -> None:
            self.append(s)

        def flush(self) -> None:
            pass

    on, off = Stream(True), Stream(False)
    for stream in (on, off):
        s = Status(stream)
        s.show("frame 0: 30.0 frames/s (simulated), 0 dropped, 640 returns")
        s.show("frame 1: 30.0 frames/s (simulated), 0 dropped, 639 returns")
        s.finish()
    assert "".join(on).count("\r") == 2 and "".join(on).endswith("\n")
    # off a terminal: the first status at once, the second (within a second) held back and printed at the end
    assert "".join(off) == ("frame 0: 30.0 frames/s (simulated), 0 dropped, 640 returns\n"
                            "frame 1: 30.0 frames/s (simulated), 0 dropped, 639 returns\n")


@pytest.mark.parametrize("argv,message", [
    (["--udp", "localhost"], "expected HOST:PORT"),
    (["--udp", "localhost:0"], "expected HOST:PORT"),
    (["--plot", "x.jpg"], "give a file name ending in .png"),
    (["--csv", "/nonexistent-folder/r.csv"], "--csv /nonexistent-folder/r.csv: folder"),
    (["--scene", "missing.png"], "missing.png"),
    (["--scene", "demo", "x.png"], "--scene demo plays on its own"),
])
def test_bad_outputs_and_scenes_are_refused_in_one_line_before_anything_runs(
        chain: object, capsys: pytest.CaptureFixture, argv: list[str], message: str) -> None:
    code, out, err = live(capsys, *argv)
    assert code == 2 and message in err and "Traceback" not in err and out == ""


def test_udp_address_parses_hosts_and_ipv6_literals() -> None:
    assert L.udp_address("127.0.0.1:9000") == ("127.0.0.1", 9000)
    assert L.udp_address("[::1]:5") == ("::1", 5)


def test_the_hd_demo_is_rendered_at_the_mode_size_and_ranged_in_the_build_format(
        chain: object, capsys: pytest.CaptureFixture) -> None:
    code = cli.main(["live", "--camera", "ov5640", "--mode", "1280x720@30", "--scene", "demo", "--frames", "1",
                     "--json-lines"])
    out, err = capsys.readouterr()
    assert code == 0, err
    line = json.loads(out)
    assert line["bit_exact"] and line["windows"][0]["rect"] == "0,0,1280,720:both"
    assert len(line["ranges_m"]) == 1280
    # the OV5640's YUV422 gives the pipeline luma, in which the red line is dimmer than in the red channel the
    # demo settings are made for: fewer columns pass the threshold, but those that do are ranged as accurately
    assert line["range_rel_err_median"] <= 0.001 and line["returned_fraction"] > 0.3


def test_a_calibration_file_ranges_each_window_with_its_own_laser(chain: object, tmp_path: object,
                                                                  capsys: pytest.CaptureFixture) -> None:
    out_dir = tmp_path / "demo"
    assert cli.main(["demo", "--rig", "two-lasers", "--device", "model", "--no-compare", "--json",
                     "--out", str(out_dir)]) == 0
    capsys.readouterr()
    code, out, err = live(capsys, "--scene", str(out_dir / "frame.png"), "--frames", "1", "--json-lines",
                          "--calibration", str(out_dir / "calibration.yml"))
    assert code == 0, err
    line = json.loads(out)
    assert [(w["window"], w["rect"], w["laser"]) for w in line["windows"]] == [
        (0, "0,0,320,480:rows", "left"), (1, "320,0,640,480:rows", "right")]
    assert [w["entries"] for w in line["windows"]] == [480, 480]
    assert line["bit_exact"] and line["returned"] > 0.5 * 960


def test_a_video_file_plays_frame_by_frame_scaled_to_the_mode(chain: object, tmp_path: object,
                                                              capsys: pytest.CaptureFixture) -> None:
    import cv2

    path = tmp_path / "clip.avi"
    video = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 240))
    if not video.isOpened():
        pytest.skip("this OpenCV build writes no MJPG video")
    for k in range(2):
        img = np.full((240, 320, 3), 20, np.uint8)
        img[140 + 10 * k:146 + 10 * k, :, 2] = 255  # a line that moves down 10 rows (20 at 640x480)
        video.write(img)
    video.release()
    code, out, err = live(capsys, "--scene", str(path), "--frames", "3", "--json-lines")
    assert code == 0, err
    lines = [json.loads(x) for x in out.splitlines()]
    assert [x["frame"] for x in lines] == [0, 1, 2] and all(x["bit_exact"] for x in lines)
    assert len(lines[0]["ranges_m"]) == 640 and all(x["returned"] >= 600 for x in lines)
    near = [np.nanmedian(np.array([np.nan if r is None else r for r in x["ranges_m"]])) for x in lines]
    assert near[1] != near[0] and near[2] == pytest.approx(near[0], rel=0.02)  # the video again from its start


def test_alternate_laser_ranges_the_lit_frames_with_the_unlit_one_before_subtracted(
        chain: object, tmp_path: object, capsys: pytest.CaptureFixture) -> None:
    """Files alternate lit, unlit, lit; --frames counts lit frames; the second has the unlit one subtracted."""
    import cv2

    lit = lined_images(tmp_path, 1)[0]
    dark = tmp_path / "off.png"
    cv2.imwrite(str(dark), np.full((480, 640, 3), 20, np.uint8))
    code, out, err = live(capsys, "--scene", lit, str(dark), "--frames", "2", "--laser", "alternate",
                          "--json-lines")
    lines = [json.loads(x) for x in out.splitlines()]
    assert code == 0, err
    assert [(x["frame"], x["bit_exact"], x["background_subtracted"]) for x in lines] == [(0, True, False),
                                                                                          (2, True, True)]
    assert "1 unlit frames, 1 bit-exact" in err and "laser alternate" in err


def test_alternate_laser_needs_a_frame_the_background_store_holds(chain: object,
                                                                  capsys: pytest.CaptureFixture) -> None:
    code = cli.main(["live", "--camera", "ov5640", "--mode", "1280x720@30", "--laser", "alternate"])
    assert code == 2
    err = capsys.readouterr().err
    assert "up to 640x480" in err and len(err.strip().splitlines()) == 1


def test_raw8_mode_streams_the_red_sites_at_sixty_frames_a_second(chain: object, tmp_path: object,
                                                                  capsys: pytest.CaptureFixture) -> None:
    """OV5640 RAW8: a 1280x720 mosaic, the pipeline's 640x360 frame of its red sites, 60 frames/s."""
    imgs = lined_images(tmp_path, 1, size=(1280, 720))
    code, out, err = live(capsys, "--scene", *imgs, "--frames", "2", "--json-lines", "--camera", "ov5640",
                          "--mode", "1280x720@60-raw8")
    lines = [json.loads(x) for x in out.splitlines()]
    assert code == 0, err
    assert all(x["bit_exact"] for x in lines) and len(lines[0]["ranges_m"]) == 640  # a range per red-site column
    assert "60.00 frames/s frame time" in err


def _board_packets(frame: np.ndarray, numbers: list[int]) -> list[bytes]:
    """What a camera board sends for ``frame``: its default settings, window 0 over the whole frame."""
    g = spec.Geometry(640, 480)
    (whole,) = model.process_windows(frame, model.Config(), geometry=g)
    w = packets.window_result(0, 3, (0, 0, 640, 480), whole.columns, whole.rows)
    return [packets.encode_packet(packets.ResultsPacket(frame=n, timestamp=n * 3_333_333, errors=0,
                                                         frac_bits=g.pos_frac_bits, windows=(w,),
                                                         flags=packets.FLAG_LASER_LIT)) for n in numbers]


def test_a_board_on_a_serial_port_is_read_and_ranged(tmp_path: object, capsys: pytest.CaptureFixture,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A pseudo-terminal stands in for the board's USB serial port: noise, a register reply and a cut packet
    among the results packets; the intact ones are ranged with the calibration, the lost one counted.  (The
    board's configuration over the same line is replaced here: it needs a board that answers.)"""
    import os
    import threading
    import tty

    import cv2
    import serial

    from plazer import protocol

    out_dir = tmp_path / "demo"
    assert cli.main(["demo", "--device", "model", "--no-compare", "--json", "--out", str(out_dir)]) == 0
    capsys.readouterr()
    frame = cv2.cvtColor(cv2.imread(str(out_dir / "frame.png")), cv2.COLOR_BGR2RGB)
    p0, p1, p2, p3 = _board_packets(frame, [0, 1, 2, 3])
    wire = (b"\x00\x17" + p0 + protocol.encode_response(0, 1, 1, [0x504C5A52]) + p1[:300] + p2
            + b"\xd5\x4c\x01" + p3)
    master, slave = os.openpty()
    tty.setraw(slave)
    opened = threading.Event()

    class Port(serial.Serial):  # the board streams all the time; opening the port drops what came before
        def __init__(self, *a: object, **k: object) -> None:
            super().__init__(*a, **k)
            opened.set()

    monkeypatch.setattr(serial, "Serial", Port)

    class Board:  # the register side is tested end to end in tests/test_live_board.py; here, the stream
        def stop_camera(self) -> None:
            pass

    monkeypatch.setattr(live_command, "configure_board",
                        lambda port, sensor, mode, config, *a, **k: (Board(), config, 0))
    writer = threading.Thread(target=lambda: opened.wait(30) and os.write(master, wire), daemon=True)
    writer.start()
    try:
        code = cli.main(["live", "--device", f"serial:{os.ttyname(slave)}", "--camera", "ov7670", "--frames", "3",
                         "--json-lines", "--calibration", str(out_dir / "calibration.yml")])
    finally:
        writer.join(5)
        os.close(master)
        os.close(slave)
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = [json.loads(x) for x in out.splitlines()]
    assert [(x["frame"], x["bit_exact"]) for x in lines] == [(0, None), (2, None), (3, None)]
    assert lines[1]["dropped"] == 1 and "1 dropped" in err
    assert lines[0]["time_s"] == 0 and lines[1]["time_s"] == pytest.approx(2 * 3_333_333 / 100e6)
    assert lines[0]["returned"] > 550  # the demo's line, ranged across most of the frame


@pytest.mark.parametrize("extra, message", [
    (["--scene", "x.png", "--calibration", "c.yml"], "--scene: a board's camera sees the world"),
    (["--mode", "640x480@60", "--calibration", "c.yml"], "has no mode '640x480@60'"),
    (["--window", "0,0,700,10:cols", "--calibration", "c.yml"], "--window"),
    ([], "need its rig's --calibration"),
])
def test_a_board_is_refused_what_no_board_can_do_before_its_port_is_opened(extra: list, message: str,
                                                                          capsys: pytest.CaptureFixture) -> None:
    code = cli.main(["live", "--device", "serial:/dev/null", "--camera", "ov7670", *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
