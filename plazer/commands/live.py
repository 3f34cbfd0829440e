"""``plazer live``: a camera sensor straight into the pipeline, results streamed as packets, ranged per frame.

``--device verilator`` runs the board's design: the register-bank SoC of a camera build (camera input,
SCCB master, pipeline, packet output; :class:`plazer.sim.verilator_camera.VerilatorCamera`) compiled by
Verilator on two clocks, the sensor's PCLK and the 150 MHz pipeline clock, built at the sensor mode's frame
size, with a sensor model on the camera pins.  It is configured exactly as a board is
(:meth:`plazer.device.Device.start_live` through its registers: the sensor's product ID checked and its
table written over SCCB by the SoC's SCCB master, the pipeline, the windows, the camera streaming); the
sensor plays the scene's frames with the mode's real line and frame timing, and the host decodes the
packets with the same reader a serial link uses.  Each frame is checked bit for bit against the NumPy
model on the same pixels, every window ranged with its laser, and sent to the chosen outputs
(:mod:`plazer.livesinks`).

``--laser alternate`` lights the laser on every other frame; the chain then has a background store, keeps
each unlit frame and subtracts it from the lit frame after it.  The sensor model shows the scene lit or
unlit as the strobe's schedule says (lit first), and each packet's laser flag is checked against what was
shown; unlit frames are checked against the model too but not ranged, and ``--frames`` counts lit frames.
The simulated SoC holds a background store at any mode up to 640x480; a board's build holds one when its
sensor's frames fit (the OV7670's).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .. import calibrate, devices, imageio, livesinks, model, packets, scene, sensors, spec
from ..errors import ConfigError, InputFileError
from ..pixelformat import dvp_pixels, sensor_bytes
from . import options
from .demo import DEMO_DEFAULTS, RigPlan, _combined

CLOCK_HZ = 150e6  # the pipeline clock of the board builds
UART_BAUD = 3e6  # the ULX3S build's link, for the link's share of a frame
BOARD_CLOCK_MHZ = 100.0  # the ULX3S build's default pipeline clock (plazer build --freq)
SILENCE_S = 5.0  # a board that sends no packet for this long is not streaming
UART_BITS_PER_BYTE = 10  # 8N1
VIDEO_SUFFIXES = frozenset({".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv"})
STATUS_EVERY_S = 1.0  # off a terminal the status is a line of its own, at most this often
EXIT_INTERRUPTED = 130  # the shell's code for a command stopped by SIGINT


def _decode(reader: packets.PacketReader, data: bytes, summary: dict) -> list[packets.ResultsPacket]:
    t0 = time.perf_counter()
    got = reader.feed(data)
    summary["decode_s"] += time.perf_counter() - t0
    summary["bytes"] += len(data)
    return got


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("live", help="stream ranges from a camera sensor through the device, frame by frame",
                       description="A camera sensor straight into the pipeline, results streamed as packets and "
                                   "ranged per frame, until --frames or Ctrl-C. The verilator device is a "
                                   "board's design (the register-bank SoC of a camera build) on two clocks "
                                   "with a sensor model on the camera pins, configured through its registers "
                                   "as a board is (sensor over SCCB, pipeline, camera); every frame is "
                                   "checked bit for bit against the model. A serial device is a board "
                                   "built with --camera, configured the same way over its register bridge, "
                                   "then its results packets are read as it streams.")
    p.add_argument("--device", default="verilator", metavar="DEVICE",
                   help="verilator: a camera build of the SoC simulated with a sensor model (default); "
                        "serial:PORT[@BAUD]: a board built with plazer build --camera, "
                        "configured with the mode, settings, windows and laser given here (needs "
                        "--calibration)")
    p.add_argument("--clock-mhz", type=options.number(1, 1000, unit="MHz"), default=BOARD_CLOCK_MHZ, metavar="MHZ",
                   help=f"a board's pipeline clock, which its packets' timestamps count (default {BOARD_CLOCK_MHZ:g}, "
                        "the ULX3S build's; plazer build --freq)")
    p.add_argument("--camera", required=True, choices=sorted(sensors.SENSORS), help="the sensor on the DVP port")
    p.add_argument("--mode", default=None, metavar="WxH@FPS",
                   help="sensor mode (default: the camera's first; OV7670 640x480@30, OV5640 1280x720@30; the "
                        "OV5640 also 1920x1080@15 and 1280x720@60-raw8, whose 640x360 red sites the pipeline "
                        "sees); the chain is built at its frame size")
    p.add_argument("--scene", nargs="+", default=["demo"], metavar="SCENE",
                   help="what the simulated sensor sees: demo (the demo rig rendered at the mode's size, scored "
                        "against its truth), a video file, or image files or folders of them (played in order "
                        "and from the start again until --frames; scaled to the mode's size)")
    p.add_argument("--frames", type=options.integer(1, 100000), default=10, metavar="N",
                   help="frames to stream (default 10; with --laser alternate, lit frames); Ctrl-C stops earlier, "
                        "with every file written whole")
    p.add_argument("--laser", choices=("on", "alternate"), default="on",
                   help="on: the laser lights every frame (default); alternate: every other frame, the unlit one "
                        "subtracted in the device from the lit one after it (frames up to 640x480: the "
                        "background store's block RAM). With --scene files, their frames must alternate lit "
                        "and unlit, lit first")
    p.add_argument("--seed", type=options.integer(0, 2**31 - 1), default=0, metavar="S",
                   help="noise seed of the demo's first frame; frame k uses S + k")
    p.add_argument("--json-lines", action="store_true", help="one JSON object per frame on stdout")
    p.add_argument("--csv", type=Path, default=None, metavar="FILE",
                   help="every frame's ranges as CSV rows (frame, time, then the columns of plazer detect's "
                        "ranges.csv)")
    p.add_argument("--udp", type=_udp, default=None, metavar="HOST:PORT",
                   help="one UDP datagram per frame holding its JSON object")
    p.add_argument("--mcap", type=Path, default=None, metavar="FILE",
                   help="write sensor_msgs PointCloud2 and LaserScan per frame to an MCAP file")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                   help="a top-down picture of the last frame's ranges")
    options.add_window_option(p)
    calibrate.add_calibration_argument(p)
    options.add_pipeline_options(p, DEMO_DEFAULTS)
    p.set_defaults(func=run)


def _udp(text: str) -> tuple[str, int]:
    try:
        return livesinks.udp_address(text)
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix(f"--udp {text!r}: ")) from None


def _check(args: argparse.Namespace) -> tuple[sensors.Sensor, sensors.SensorMode]:
    sensor = sensors.sensor(args.camera)
    if args.device.startswith("serial:"):
        return sensor, _check_board(args, sensor)
    if args.device != "verilator":
        raise ConfigError(f"plazer live runs on --device verilator (a camera build of the SoC, simulated) or "
                          f"serial:PORT[@BAUD] (a board built with --camera), not {args.device!r}")
    mode = sensor.mode(args.mode)
    width, height = mode.frame
    options.check_windows(options.windows_of(args), width, height, spec.DEFAULT_WINDOWS)
    if args.laser == "alternate" and width * height > spec.BACKGROUND_MAX_PIXELS:
        raise ConfigError(f"--laser alternate: the background store holds frames up to 640x480, the "
                          f"{mode.name} mode's are {width}x{height}")
    return sensor, mode


def _check_board(args: argparse.Namespace, sensor: sensors.Sensor) -> sensors.SensorMode:
    """What a board built with ``--camera`` needs from this command before its port is opened: a serial
    address, a sensor mode, a calibration for its ranges, and no --scene (the board sees the world).  What
    the board's build must also have (the frame size, the windows, a background store for alternate frames)
    is checked once it has said what it is (:meth:`plazer.device.Device.probe`)."""
    devices.serial_address(args.device.removeprefix("serial:"))
    mode = sensor.mode(args.mode)
    if args.scene != ["demo"]:
        raise ConfigError("--scene: a board's camera sees the world; --device verilator plays scenes")
    if args.calibration is None:
        raise ConfigError("a board's ranges need its rig's --calibration (plazer calibrate camera and laser)")
    width, height = mode.frame
    options.check_windows(options.windows_of(args), width, height, spec.MAX_WINDOWS)
    return mode


class SceneFiles:
    """The frames a video file or image files show, scaled to the sensor mode's size, repeated until asked
    to stop.  Every file is opened (and every image read) when this is made, before anything runs."""

    def __init__(self, paths: list[str], width: int, height: int) -> None:
        self.width, self.height = width, height
        self.video: Path | None = None
        self.images: list[np.ndarray] = []
        if len(paths) == 1 and Path(paths[0]).suffix.lower() in VIDEO_SUFFIXES:
            self.video = Path(paths[0])
            imageio.open_video(self.video).close()  # exists, readable, a video OpenCV opens
            return
        for text in paths:
            path = Path(text)
            if path.is_dir():
                files = sorted(f for f in path.iterdir() if f.is_file() and not f.name.startswith("."))
                if not files:
                    raise InputFileError(f"--scene {path}: the folder holds no image files")
                self.images += [self._fit(imageio.load_image(f, "--scene image")) for f in files]
            else:
                if path.suffix.lower() in VIDEO_SUFFIXES:
                    raise ConfigError(f"--scene {path}: a video plays on its own, not among other files")
                self.images.append(self._fit(imageio.load_image(path, "--scene image")))

    def _fit(self, frame: np.ndarray) -> np.ndarray:
        import cv2

        h, w = frame.shape[:2]
        if (w, h) == (self.width, self.height):
            return frame
        shrink = w > self.width or h > self.height
        return cv2.resize(frame, (self.width, self.height), interpolation=cv2.INTER_AREA if shrink
                          else cv2.INTER_LINEAR)

    def __iter__(self) -> Iterator[np.ndarray]:
        if self.video is None:
            while True:
                yield from self.images
        while True:
            with imageio.open_video(self.video) as video:
                for frame in video:
                    yield self._fit(frame)


def _scene_frames(args: argparse.Namespace, width: int,
                  height: int) -> Iterator[tuple[np.ndarray, scene.Rendered | None, bool]]:
    """``(frame, rendered, lit)`` per sensor frame: the demo rig rendered (with its truth when lit, laser off
    when not) or the files' frames (no truth).  With the laser alternating, ``--frames`` lit frames and the
    unlit ones between them."""
    alternate = args.laser == "alternate"
    count = 2 * args.frames - 1 if alternate else args.frames
    if args.scene == ["demo"]:
        def demo() -> Iterator[tuple[np.ndarray, scene.Rendered | None, bool]]:
            for k in range(count):
                lit = not (alternate and k % 2)
                settings = scene.demo_settings(args.seed + k)
                if not lit:
                    settings = dataclasses.replace(settings, laser_power=0.0)
                rendered = scene.render_rig("horizontal", width, height, seed=args.seed + k, settings=settings)
                yield rendered.frame, rendered if lit else None, lit
        return demo()
    if "demo" in args.scene:
        raise ConfigError("--scene demo plays on its own, not among files")
    files = SceneFiles(args.scene, width, height)
    return ((f, None, not (alternate and k % 2)) for k, (f, _) in enumerate(zip(files, range(count))))


def _sensor_picture(frame: np.ndarray, timing: sensors.SensorTiming) -> np.ndarray:
    """What the sensor's photosites see for a pipeline frame: the frame itself, or in RAW8 (a pipeline pixel
    per 2x2 photosites) each pixel on its four sites, so the red sites carry the frame's red channel."""
    fy, fx = timing.height // frame.shape[0], timing.width // frame.shape[1]
    return frame if fy == fx == 1 else np.repeat(np.repeat(frame, fy, axis=0), fx, axis=1)


class Status:
    """The status line on stderr: rewritten in place on a terminal, a line of its own (at most once a second,
    and the last one at the end) otherwise, so a log file gets readable lines instead of carriage returns."""

    def __init__(self, stream: object = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -math.inf
        self._pending = ""  # shown on a terminal, or not yet printed off one

    def show(self, text: str) -> None:
        now = time.monotonic()
        if self.tty:
            print(f"\r{text}\x1b[K", end="", file=self.stream, flush=True)
            self._pending = text
        elif now - self._last >= STATUS_EVERY_S:
            print(text, file=self.stream, flush=True)
            self._last, self._pending = now, ""
        else:
            self._pending = text

    def finish(self) -> None:
        """End the status: the terminal's line is kept, and a log gets the last status if it was held back."""
        if self._pending:
            print("" if self.tty else self._pending, file=self.stream, flush=True)
        self._pending = ""


def run(args: argparse.Namespace) -> int:
    from ..sim import verilator_camera

    sensor, mode = _check(args)
    if args.device.startswith("serial:"):
        return _run_board(args, sensor, mode)
    config = options.pipeline_config(args, DEMO_DEFAULTS)
    # the chain is built for the most taps and runs a shorter kernel zero-padded, border band included
    config = config.padded(spec.MAX_TAPS) if config.taps < spec.MAX_TAPS else config
    t = mode.timing
    fw, fh = mode.frame  # the pipeline's frame: the sensor's, or its red sites' in RAW8
    # the demo rig at the mode's size: its camera, its laser per window (or the calibration file's), its truth
    plan = RigPlan(args, "horizontal", (fw, fh), options.windows_of(args))
    windows = plan.device_windows or (spec.Window.full(fw, fh),)
    frames = _scene_frames(args, fw, fh)
    sinks = livesinks.LiveOutputs(json_lines=args.json_lines, csv_path=args.csv, mcap_path=args.mcap,
                                  plot_path=args.plot, udp=args.udp, camera=plan.camera,
                                  frame_period_s=t.frame_pclks / mode.pclk_hz)

    # the SoC is built at the mode's geometry (its position format), so any sensor mode fits it exactly; it
    # is configured as a board is: sensor ID and table over SCCB, pipeline, windows, camera streaming
    alternate = args.laser == "alternate"
    chain = verilator_camera.VerilatorCamera(sensor, taps=spec.MAX_TAPS, max_width=fw, max_height=fh,
                                             windows=spec.DEFAULT_WINDOWS, background=alternate,
                                             pclk_ns=1e9 / mode.pclk_hz, progress=True)
    try:
        config, writes = chain.start(mode, config, windows, spec.LaserMode[args.laser.upper()])
    except BaseException:
        chain.close()
        raise
    chain.idle(16)  # the laser mode through the strobe's synchroniser before the first VSYNC
    print(f"plazer live: {sensor.name} {mode.name} ({writes} registers over SCCB, PCLK {mode.pclk_hz / 1e6:.2f} MHz),"
          f" {args.frames} frames, {len(windows)} window(s), laser {args.laser}", file=sys.stderr)

    reader = packets.PacketReader()
    played: dict[int, tuple[np.ndarray, scene.Rendered | None, bool]] = {}
    done = 0
    interrupted = False
    summary = {"frames": 0, "bit_exact": 0, "dropped": 0, "decode_s": 0.0, "ranging_s": 0.0, "bytes": 0,
               "unlit": 0, "unlit_exact": 0}
    status = Status()
    frame = _Frame(plan, chain, config, windows, mode, sinks, summary, status)
    t_start = time.perf_counter()
    try:
        with sinks:
            try:
                for k, (rgb, rendered, lit) in enumerate(frames):
                    data = sensor_bytes(_sensor_picture(rgb, t), mode.fmt, mode.swap)
                    played[k] = (data, rendered, lit)
                    chain.play(t, data)
                    done += frame.emit(_decode(reader, chain.read(), summary), played)
                chain.play(t, np.zeros((0, 0), np.uint8))  # one more VSYNC and blanking: the last frame's results
                chain.idle(4 * (fw + fh))
                done += frame.emit(_decode(reader, chain.read(), summary) + reader.flush(), played)
            except KeyboardInterrupt:
                interrupted = True  # the frames streamed so far are the result: files are put in place whole
            truth = None
            if frame.last_rendered is not None:
                truth = np.concatenate([frame.last_rendered.truths[n].point for n in plan.truth_of])
            sinks.commit(truth_points=truth, laser_origins=plan.origins(), lines=frame.last_lines)
    finally:
        chain.close()
    status.finish()
    if interrupted:
        print("plazer live: stopped by Ctrl-C; the outputs hold the frames streamed until then", file=sys.stderr)
    wall = time.perf_counter() - t_start
    n = max(1, done)
    frame_s = t.frame_pclks / mode.pclk_hz
    sent = max(1, done + summary["unlit"])  # packets: unlit frames are sent too
    link_s = summary["bytes"] / sent * UART_BITS_PER_BYTE / UART_BAUD
    udp = f"; {sinks.udp_sent} UDP datagrams sent, {sinks.udp_refused} refused" if args.udp else ""
    unlit = (f"; {summary['unlit']} unlit frames, {summary['unlit_exact']} bit-exact" if alternate else "")
    print(f"plazer live: {done} frames, {summary['bit_exact']} bit-exact with the model{unlit}, "
          f"{summary['dropped']} dropped, "
          f"{reader.corrupt} corrupt packets; {wall / n:.2f} s wall per frame; host decode "
          f"{summary['decode_s'] / n * 1e3:.2f} ms and ranging {summary['ranging_s'] / n * 1e3:.2f} ms per frame; "
          f"{summary['bytes'] / sent:.0f} packet bytes per frame = {link_s * 1e3:.2f} ms on a "
          f"{UART_BAUD / 1e6:g} Mbaud UART, {100 * link_s / frame_s:.1f} % of the {1 / frame_s:.2f} frames/s "
          f"frame time{udp}", file=sys.stderr)
    if interrupted:
        return EXIT_INTERRUPTED
    wanted = args.frames
    exact = summary["bit_exact"] == done and summary["unlit_exact"] == summary["unlit"]
    return 0 if done == wanted and exact and summary["dropped"] == 0 else 1


class _Frame:
    """What happens to each decoded packet: checked against the model, ranged per window, sent out."""

    def __init__(self, plan: RigPlan, chain: object, config: model.Config, windows: tuple[spec.Window, ...],
                 mode: sensors.SensorMode, sinks: livesinks.LiveOutputs, summary: dict, status: Status, *,
                 clock_hz: float = CLOCK_HZ, clock_name: str = "simulated") -> None:
        self.plan, self.chain, self.config, self.windows = plan, chain, config, windows
        self.clock_hz, self.clock_name = clock_hz, clock_name
        self.mode, self.sinks, self.summary, self.status = mode, sinks, summary, status
        self.on = [w for w in windows if w.on]
        self.last_rendered: scene.Rendered | None = None
        self.last_lines: list[str] = []
        self.background: tuple[int, np.ndarray] | None = None  # the last unlit frame's number and pixels
        self.first: tuple[int, int] | None = None  # the first published frame's timestamp and frame count

    def _layout_ok(self, p: packets.ResultsPacket) -> bool:
        """The packet carries exactly the configured windows, in order."""
        return len(p.windows) == len(self.on) and all(
            (wp.x0, wp.y0, wp.x1, wp.y1, wp.axis) == (w.x0, w.y0, w.x1, w.y1, int(w.axis))
            for wp, w in zip(p.windows, self.on))

    def _expected(self, p: packets.ResultsPacket, pixels: np.ndarray) -> tuple[model.Positions, ...] | None:
        """The model's positions for the packet's frame, subtracting the unlit frame before it when the device
        says it did (None: that frame is unknown here, so the packet cannot be checked)."""
        background = None
        if p.background_subtracted:
            if self.background is None or self.background[0] != p.frame - 1:
                return None
            background = self.background[1]
        return model.process_windows(pixels, self.config, self.windows, geometry=self.chain.geometry,
                                     background=background)

    def emit(self, got: list[packets.ResultsPacket], played: dict) -> int:
        """Check, range and send each packet; the number of lit frames among them."""
        summary, mode = self.summary, self.mode
        lit_frames = 0
        for p in got:
            data, rendered, lit = played.pop(p.frame, (None, None, True))
            if data is None:
                continue
            pixels = dvp_pixels(data, mode.fmt, mode.swap)
            expected = self._expected(p, pixels)
            if not lit:  # a background: checked, kept for the next frame's check, not ranged
                self.background = (p.frame, pixels)
                summary["unlit"] += 1
                summary["unlit_exact"] += (not p.laser_lit and expected is not None
                                           and self._positions(p) == expected)
                continue
            lit_frames += 1
            positions = self._positions(p)
            status = self.chain.status()
            summary["frames"] += 1
            summary["dropped"] = status["dropped"]
            if not self._layout_ok(p):  # not the windows configured: nothing to range them with
                summary["wrong_windows"] = summary.get("wrong_windows", 0) + 1
                continue
            exact = p.laser_lit and expected is not None and positions == expected
            summary["bit_exact"] += exact
            self.publish(p, positions, exact, status["dropped"], rendered)
        return lit_frames

    def publish(self, p: packets.ResultsPacket, positions: tuple[model.Positions, ...], exact: bool | None,
                dropped: int, rendered: scene.Rendered | None = None) -> None:
        """Range the packet's positions per window and send the frame to every output (``exact`` None: no
        reference to check them against, as on a board)."""
        plan, summary = self.plan, self.summary
        t0 = time.perf_counter()
        scan = plan.range(positions)  # the device's positions, as a board's would be; bit_exact says if
        summary["ranging_s"] += time.perf_counter() - t0  # they are the model's
        seconds = p.timestamp / self.clock_hz
        errors = [name for bit, name in enumerate(packets.ERROR_BITS) if p.errors >> bit & 1]
        line = {
            "frame": p.frame, "timestamp_clocks": p.timestamp, "time_s": seconds, "errors": errors,
            "dropped": dropped, "bit_exact": exact,
            "background_subtracted": p.background_subtracted,
            "returned": int(np.isfinite(scan.range_camera).sum()),
        }
        if rendered is not None:  # the demo: scored against the scene's exact truth
            reports = plan.evaluate(scan, rendered, spec.MAX_TAPS)
            report = _combined(reports)
            line.update({k: report[k] for k in ("range_rel_err_median", "range_rel_err_p95",
                                                "returned_fraction")})
            self.last_rendered = rendered
            self.last_lines = [f"{r['laser']}: returned {100 * r['returned_fraction']:.1f} %, range error "
                               f"median {100 * r['range_rel_err_median']:.3f} %" for r in reports]
        line["windows"] = [
            {"window": n, "rect": str(w), "laser": las.name, "entries": int((scan.window == n).sum())}
            for n, (w, las) in enumerate(zip(self.on, plan.lasers, strict=False))]
        line["ranges_m"] = [None if not math.isfinite(r) else round(float(r), 6) for r in scan.range_camera]
        self.sinks.frame(line, scan, stamp_ns=round(seconds * 1e9))
        # the rate between the first frame's timestamp and this one's: the clock counts from the device's
        # reset, so the time before the first frame (configuration, waiting for the sensor) stays out of it
        if self.first is None:
            self.first = (p.timestamp, summary["frames"])
        spans = (p.timestamp - self.first[0]) / self.clock_hz
        rate = f"{(summary['frames'] - self.first[1]) / spans:.1f}" if spans > 0 else "-"
        self.status.show(f"frame {p.frame}: {rate} frames/s ({self.clock_name}), {dropped} dropped, "
                         f"{line['returned']} returns")

    @staticmethod
    def _positions(p: packets.ResultsPacket) -> tuple[model.Positions, ...]:
        return tuple(model.Positions(columns=w.columns, rows=w.rows, frac_bits=p.frac_bits,
                                     window=spec.Window(w.x0, w.y0, w.x1, w.y1, spec.WindowAxis(w.axis)))
                     for w in p.windows)


def _run_board(args: argparse.Namespace, sensor: sensors.Sensor, mode: sensors.SensorMode) -> int:
    """Configure a camera board over its serial port and range the results packets it streams, until
    --frames or Ctrl-C (see :func:`stream_board`)."""
    import serial

    port_name, baud = devices.serial_address(args.device.removeprefix("serial:"))
    try:
        port = serial.Serial(port_name, baud, timeout=0.1)
    except (serial.SerialException, ValueError) as e:
        raise ConfigError(f"cannot open serial port {port_name!r}: {e}") from e
    try:
        return stream_board(port, args, sensor, mode, name=port_name)
    finally:
        port.close()


def configure_board(port: object, sensor: sensors.Sensor, mode: sensors.SensorMode, config: model.Config,
                    windows: tuple[spec.Window, ...], laser: spec.LaserMode, args: argparse.Namespace, *,
                    name: str, sleep: object) -> tuple[object, model.Config, int]:
    """Probe the board, check its build can do what was asked, configure its sensor over SCCB and its
    pipeline, and start its camera with streaming on.  Returns the device, the configuration it runs and
    the number of sensor registers written."""
    from ..device import Device
    from ..transports.serial import SerialTransport

    fw, fh = mode.frame
    dev = Device(SerialTransport(port))
    info = dev.probe()
    if not info.camera or not info.packets:
        raise ConfigError(f"{name}: this board was built without a camera (plazer build --camera)")
    options.check_windows(options.windows_of(args), fw, fh, info.windows)  # named by the option
    writes = dev.start_live(sensor, mode, config, windows=windows, laser=laser, sleep=sleep)
    return dev, dev.config, writes


def stream_board(port: object, args: argparse.Namespace, sensor: sensors.Sensor, mode: sensors.SensorMode, *,
                 name: str = "the board", sleep: object = time.sleep, silence_s: float = SILENCE_S) -> int:
    """The board on ``port`` (pyserial-like): probed, its sensor's ID checked and its register table run over
    SCCB, the pipeline configured and the camera made the frame source with streaming on; then its results
    packets are read (they share the line with the register bridge's replies, which never interleave inside
    a packet), ranged with the calibration and sent to the outputs.  On the way out the board is switched
    back to host frames, so it goes quiet.  Nothing here sees the frames, so ``bit_exact`` is null.
    """
    from ..device import DeviceError

    fw, fh = mode.frame
    config = options.pipeline_config(args, DEMO_DEFAULTS)
    plan = RigPlan(args, "horizontal", (fw, fh), options.windows_of(args))
    windows = plan.device_windows or (spec.Window.full(fw, fh),)
    laser = spec.LaserMode[args.laser.upper()]
    dev, config, writes = configure_board(port, sensor, mode, config, windows, laser, args, name=name, sleep=sleep)
    frame_s = mode.timing.frame_pclks / mode.pclk_hz
    sinks = livesinks.LiveOutputs(json_lines=args.json_lines, csv_path=args.csv, mcap_path=args.mcap,
                                  plot_path=args.plot, udp=args.udp, camera=plan.camera, frame_period_s=frame_s)
    print(f"plazer live: {name}: {sensor.name} {mode.name} ({writes} registers over SCCB), {args.frames} frames, "
          f"{len(windows)} window(s), laser {args.laser}", file=sys.stderr)
    reader = packets.PacketReader()
    summary = {"frames": 0, "ranging_s": 0.0, "decode_s": 0.0, "bytes": 0}
    status = Status()
    frame = _Frame(plan, None, config, windows, mode, sinks, summary, status,
                   clock_hz=args.clock_mhz * 1e6, clock_name="board clock")
    interrupted = silent = False
    try:
        with sinks:
            try:
                heard = time.monotonic()
                while summary["frames"] < args.frames:
                    got = _decode(reader, port.read(port.in_waiting or 1), summary)
                    heard = time.monotonic() if got else heard
                    for p in got:
                        if summary["frames"] == args.frames:
                            break
                        if laser == spec.LaserMode.ALTERNATE and not p.flags & packets.FLAG_LASER_LIT:
                            continue  # an unlit frame: the background of the next, nothing to range
                        summary["frames"] += 1
                        if frame._layout_ok(p):
                            frame.publish(p, frame._positions(p), None, reader.dropped)
                    if time.monotonic() - heard > silence_s:
                        silent = True
                        break
            except KeyboardInterrupt:
                interrupted = True
            sinks.commit(laser_origins=plan.origins())
    finally:
        try:
            dev.stop_camera()
        except DeviceError as e:  # the link is gone: nothing more to stop
            print(f"plazer live: could not switch {name} back to host frames: {e}", file=sys.stderr)
    status.finish()
    n = max(1, summary["frames"])
    print(f"plazer live: {summary['frames']} frames, {reader.dropped} dropped, {reader.corrupt} corrupt packets; "
          f"host decode {summary['decode_s'] / n * 1e3:.2f} ms and ranging {summary['ranging_s'] / n * 1e3:.2f} ms "
          "per frame", file=sys.stderr)
    if interrupted:
        return EXIT_INTERRUPTED
    if silent:
        print(f"plazer live: no results packet from {name} for {silence_s:g} s: is the sensor wired, its XCLK "
              "running and the baud rate the build's?", file=sys.stderr)
        return 1
    return 0
