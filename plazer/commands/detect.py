"""``plazer detect``: find the laser line in real pictures, a video or a live camera.

The frames go through the same pipeline the gateware runs (by default the bit-exact model backend), so what
this prints is what the device would report for that picture.  Host-side work is limited to what a real
setup does before the pipeline: reading the file, BGR->RGB (in :mod:`plazer.imageio`), optional laser-off
background subtraction (per channel, saturating ``on - off``, optionally after matching the laser-off
picture's exposure to the laser-on one) and an optional explicit resize.

Parameters that work on real captures are lower and sharper than the device defaults, because a real line
is thin (1-2 px) and often faint.  For the chrisspen laser-range-finder pairs (320x240, 1 mW red line laser,
laser-off background, see ``tests/test_detect.py``)::

    plazer detect on.jpg --background off.jpg --match-exposure \
        --threshold 20 --sigma 0.6 --taps 3 --min-weight 5          # red channel, sub-pixel, strongest segment

``--sigma 0.6 --taps 3`` (kernel 170, 684, 170) is about the line's own width, so it smooths JPEG noise without
spreading a faint line below the threshold; 20 DN sits above most of the difference image's noise (red
channel, after exposure matching: median 0, 95th percentile 5-17 DN); ``--min-weight 5`` drops the weakest
noise specks but keeps a faint line's columns.  ``--match-exposure`` is needed for pairs whose auto-exposure
changed between the two captures (sample 1) and harmless for the rest.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .. import backends, calibrate, imageio, outputs, spec
from ..camera import DEMO_CAMERA, DEMO_LASER
from ..errors import ConfigError, InputFileError
from ..model import Config, Positions
from ..ranging import Triangulator

_CHANNELS = {
    "r": (256, 0, 0),
    "g": (0, 256, 0),
    "b": (0, 0, 256),
    "luma": spec.LUMA_CHANNEL_WEIGHTS,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "detect",
        help="find the laser line in an image, a video or a camera",
        description=(
            "Run the line-finding pipeline on a real picture (optionally minus a laser-off picture), a video file "
            "or a camera, and report the laser row in every image column (NaN/null where there is no return)."
        ),
        epilog=(
            "Example (red line laser, laser-on and laser-off captures): plazer detect on.jpg --background off.jpg "
            "--match-exposure --threshold 20 --sigma 0.6 --taps 3 --min-weight 5 --out out/detect"
        ),
    )
    src = p.add_argument_group("input (one of)")
    src.add_argument("image", nargs="?", metavar="IMAGE", help="picture file (any OpenCV format, or .npy RGB array)")
    src.add_argument("--video", metavar="FILE", help="process a video file frame after frame")
    src.add_argument("--camera", metavar="N", type=int, help="process OpenCV camera N frame after frame")
    p.add_argument("--background", "-b", metavar="IMAGE", help="laser-off picture to subtract (same pose and size)")
    p.add_argument(
        "--match-exposure",
        action="store_true",
        help="tone-map the background to the image's exposure first (auto-exposure changed between captures)",
    )
    p.add_argument("--max-frames", metavar="N", type=int, help="stop a video/camera after N frames")
    p.add_argument(
        "--resize", action="store_true", help=f"shrink pictures larger than {spec.MAX_WIDTH}x{spec.MAX_HEIGHT} to fit"
    )
    p.add_argument("--json", action="store_true", help="JSON on stdout (one object; one line per frame for video)")
    p.add_argument("--csv", action="store_true", help="print the per-column positions as CSV instead of a summary")
    p.add_argument("--out", metavar="DIR", help="write columns.csv, rows.csv and overlay.png into DIR")
    p.add_argument("--backend", default="model", help="pipeline backend (default: model)")
    calibrate.add_calibration_argument(p)  # with it, an image's columns are also ranged (ranges.csv, ranges.json)
    cfg = p.add_argument_group("pipeline configuration")
    cfg.add_argument("--threshold", type=int, default=spec.DEFAULT_THRESHOLD, help="weight threshold 0..255")
    cfg.add_argument("--sigma", type=float, default=spec.DEFAULT_SIGMA, help="Gaussian sigma in pixels")
    cfg.add_argument("--taps", type=int, default=spec.DEFAULT_TAPS, help=f"kernel taps, odd, up to {spec.MAX_TAPS}")
    cfg.add_argument("--min-weight", type=int, default=spec.DEFAULT_MIN_WEIGHT, help="least weight sum per column")
    cfg.add_argument(
        "--channel", default="r", help="intensity from r, g, b, luma, or weights WR,WG,WB (0..256 each; default r)"
    )
    cfg.add_argument("--binary", action="store_true", help="binary weights (I >= threshold) instead of sub-pixel")
    cfg.add_argument(
        "--all-segments", action="store_true", help="use every lit pixel, not only each column's strongest run"
    )
    p.set_defaults(func=run)


def channel_weights(text: str) -> tuple:
    """``r``/``g``/``b``/``luma`` or three comma-separated integer weights."""
    key = text.strip().lower()
    if key in _CHANNELS:
        return tuple(_CHANNELS[key])
    parts = key.split(",")
    try:
        weights = tuple(int(x) for x in parts)
    except ValueError:
        weights = ()
    if len(weights) != 3:
        raise ConfigError(f"--channel must be r, g, b, luma or three integers WR,WG,WB, got {text!r}")
    return weights


def config_from_args(args: argparse.Namespace) -> Config:
    return Config.from_sigma(
        args.sigma,
        args.taps,
        threshold=args.threshold,
        min_weight=args.min_weight,
        channel_weights=channel_weights(args.channel),
        weight_mode=spec.WeightMode.BINARY if args.binary else spec.WeightMode.SUBPIXEL,
        segment_mode=spec.SegmentMode.ALL if args.all_segments else spec.SegmentMode.STRONGEST,
    )


def _floats(a: np.ndarray) -> list:
    """JSON has no NaN: no return becomes null."""
    return [None if math.isnan(x) else float(x) for x in a.tolist()]


def _summary(pos: Positions) -> dict:
    rows = pos.column_rows()
    ok = ~np.isnan(rows)
    out = {
        "columns": int(rows.size),
        "columns_with_return": int(ok.sum()),
        "no_return_columns": int((~ok).sum()),
    }
    if ok.any():
        out.update(
            row_min=float(np.min(rows[ok])), row_median=float(np.median(rows[ok])), row_max=float(np.max(rows[ok]))
        )
    return out


def _summary_text(s: dict) -> str:
    text = f"{s['columns_with_return']}/{s['columns']} columns with a return"
    if "row_median" in s:
        text += f", row min {s['row_min']:.2f} median {s['row_median']:.2f} max {s['row_max']:.2f}"
    return text


def _config_dict(config: Config) -> dict:
    return {
        "threshold": config.threshold,
        "min_weight": config.min_weight,
        "channel_weights": list(config.channel_weights),
        "kernel": list(config.kernel),
        "shift": config.shift,
        "weight_mode": config.weight_mode.name.lower(),
        "segment_mode": config.segment_mode.name.lower(),
    }


def _columns_csv(pos: Positions, frame_index: int | None = None) -> Iterator[str]:
    rows = pos.column_rows()
    for c, (q, r) in enumerate(zip(pos.columns.tolist(), rows.tolist(), strict=True)):
        cells = [str(c), "" if math.isnan(r) else repr(r), str(q)]
        yield ",".join(([str(frame_index)] if frame_index is not None else []) + cells)


def _rows_csv(pos: Positions) -> Iterator[str]:
    cols = pos.row_columns()
    for r, (q, c) in enumerate(zip(pos.rows.tolist(), cols.tolist(), strict=True)):
        yield f"{r},{'' if math.isnan(c) else repr(c)},{q}"


def _project_overlay():  # noqa: ANN202 - returns plazer.pictures.overlay or None
    try:
        from ..pictures import overlay
    except ImportError:
        return None
    return overlay


def _overlay(frame: np.ndarray, pos: Positions, config: Config, label: str) -> np.ndarray:
    """The project's overlay picture (:func:`plazer.pictures.overlay`) when installed, else imageio's stand-in."""
    overlay = _project_overlay()
    if overlay is None:
        return imageio.draw_positions(frame, pos.column_rows())
    scale = 2 if frame.shape[1] <= spec.MAX_WIDTH // 2 else 1  # small real captures are easier to read doubled
    return overlay(frame, pos.column_rows(), taps=config.taps, scale=scale, label=label)


def _prepare(
    frame: np.ndarray, background: np.ndarray | None, name: str, args: argparse.Namespace
) -> tuple[np.ndarray, np.ndarray, float]:
    """(what is shown, what the pipeline gets, scale): the on-frame, minus the background when given."""
    frame, scale = imageio.fit_frame(frame, name, args.resize)
    if background is None:
        return frame, frame, scale
    bg_name = f"background {args.background}"
    if background.shape == frame.shape and args.match_exposure:
        background = imageio.match_exposure(background, frame)
    return frame, imageio.subtract_background(frame, background, bg_name), scale


def _load_background(args: argparse.Namespace) -> np.ndarray | None:
    if not args.background:
        return None
    bg = imageio.load_image(args.background, "background")
    return imageio.fit_frame(bg, f"background {args.background}", args.resize)[0]


def _out_dir(args: argparse.Namespace) -> Path | None:
    if not args.out:
        return None
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputFileError(f"--out {out}: cannot create it ({e.strerror or e})") from None
    return out


def run(args: argparse.Namespace) -> int:
    sources = [s for s in (args.image, args.video, args.camera) if s is not None]
    if len(sources) != 1:
        raise ConfigError("give exactly one input: IMAGE, --video FILE or --camera N")
    if args.max_frames is not None and args.max_frames < 1:
        raise ConfigError(f"--max-frames must be at least 1, got {args.max_frames}")
    if args.match_exposure and not args.background:
        raise ConfigError("--match-exposure needs --background")
    if args.json and args.csv:
        raise ConfigError("--json and --csv both choose stdout's format; give one")
    config = config_from_args(args)
    backend = backends.get(args.backend)
    if args.image is not None:
        return _run_image(args, config, backend)
    return _run_stream(args, config, backend)


def _run_image(args: argparse.Namespace, config: Config, backend: backends.Backend) -> int:
    image = imageio.load_image(args.image, "image")
    background = _load_background(args)
    shown, frame, scale = _prepare(image, background, f"image {args.image}", args)
    t0 = time.perf_counter()
    result = backend.run(frame, config)
    wall = time.perf_counter() - t0
    pos = result.positions
    summary = _summary(pos)
    files: dict = {}
    out = _out_dir(args)
    if out is not None:
        (out / "columns.csv").write_text("column,row_px,q10_6\n" + "\n".join(_columns_csv(pos)) + "\n")
        (out / "rows.csv").write_text("row,column_px,q10_6\n" + "\n".join(_rows_csv(pos)) + "\n")
        imageio.write_png(out / "overlay.png", _overlay(shown, pos, config, Path(args.image).name))
        files = {k: str(out / f) for k, f in (("columns", "columns.csv"), ("rows", "rows.csv"),
                                              ("overlay", "overlay.png"))}
        if background is not None:
            imageio.write_png(out / "difference.png", frame)
            files["difference"] = str(out / "difference.png")
    h, w = frame.shape[:2]
    ranged: dict = {}
    if args.calibration is not None:
        camera, laser = calibrate.camera_and_laser(args, DEMO_CAMERA, DEMO_LASER, image_size=(w, h))
        scan = Triangulator(camera, laser).scan(pos)
        finite = scan.range_camera[np.isfinite(scan.range_camera)]
        ranged = {
            "calibration": str(args.calibration),
            "range_m": [outputs.json_number(x) for x in scan.range_camera.tolist()],
            "range_median_m": float(np.median(finite)) if finite.size else None,
        }
        if out is not None:
            outputs.write_csv(out / "ranges.csv", scan)
            outputs.write_json(out / "ranges.json", scan, meta={"image": str(args.image)})
            files.update(ranges=str(out / "ranges.csv"), ranges_json=str(out / "ranges.json"))
    if args.json:
        doc = {
            "image": str(args.image),
            "background": args.background,
            "backend": backend.name,
            "width": w,
            "height": h,
            "scale": scale,
            "config": _config_dict(config),
            **summary,
            "column_rows": _floats(pos.column_rows()),
            "row_columns": _floats(pos.row_columns()),
            **ranged,
            "wall_s": wall,
            "outputs": files,
        }
        print(json.dumps(doc))
    elif args.csv:
        print("column,row_px,q10_6")
        print("\n".join(_columns_csv(pos)))
    else:
        what = f"{args.image}" + (f" minus {args.background}" if args.background else "")
        resized = f" (resized x{scale:.3f})" if scale != 1.0 else ""
        print(f"{what}: {w}x{h}{resized}, {_summary_text(summary)}; {wall * 1e3:.2f} ms ({backend.name})")
        if ranged.get("range_median_m") is not None:
            print(f"median range {ranged['range_median_m']:.3f} m (calibration {args.calibration})")
        for f in files.values():
            print(f"wrote {f}")
    return 0


def _run_stream(args: argparse.Namespace, config: Config, backend: backends.Backend) -> int:
    source = imageio.open_video(args.video) if args.video is not None else imageio.open_camera(args.camera)
    background = _load_background(args)
    out = _out_dir(args)
    csv_lines: list[str] = []
    total = args.max_frames if source.frame_count is None else min(source.frame_count, args.max_frames or 1 << 62)
    frames = 0
    process_s = 0.0
    last: tuple | None = None
    interrupted = False
    # A bar on stderr would be torn apart by the per-frame lines when both go to the same terminal.
    bar = _progress(total, disable=sys.stdout.isatty() or not sys.stderr.isatty())
    t_start = time.perf_counter()
    try:
        with source:
            for raw in source:
                shown, frame, scale = _prepare(raw, background, f"{source.name} frame {frames}", args)
                t0 = time.perf_counter()
                pos = backend.run(frame, config).positions
                dt = time.perf_counter() - t0
                process_s += dt
                summary = _summary(pos)
                if args.json:
                    print(json.dumps({"type": "frame", "frame": frames, **summary, "wall_s": dt,
                                      "column_rows": _floats(pos.column_rows()),
                                      "row_columns": _floats(pos.row_columns())}), flush=True)
                elif args.csv:
                    if frames == 0:
                        print("frame,column,row_px,q10_6")
                    print("\n".join(_columns_csv(pos, frames)), flush=True)
                else:
                    print(f"frame {frames}: {_summary_text(summary)}; {dt * 1e3:.2f} ms", flush=True)
                if out is not None:
                    csv_lines.extend(_columns_csv(pos, frames))
                last = (shown, pos)
                frames += 1
                bar.update(1)
                if args.max_frames is not None and frames >= args.max_frames:
                    break
    except KeyboardInterrupt:  # a camera runs until stopped: still report what was measured
        interrupted = True
    finally:
        bar.close()
    elapsed = time.perf_counter() - t_start
    files: dict = {}
    if out is not None and last is not None:
        (out / "columns.csv").write_text("frame,column,row_px,q10_6\n" + "\n".join(csv_lines) + "\n")
        imageio.write_png(out / "overlay.png", _overlay(*last, config, f"{source.name}, frame {frames - 1}"))
        files = {"columns": str(out / "columns.csv"), "overlay": str(out / "overlay.png")}
    fps = frames / elapsed if elapsed > 0 else float("nan")
    process_fps = frames / process_s if process_s > 0 else float("nan")
    if args.json:
        print(json.dumps({"type": "summary", "source": source.name, "backend": backend.name, "frames": frames,
                          "fps": fps, "process_fps": process_fps, "wall_s": elapsed,
                          "nominal_fps": source.nominal_fps, "config": _config_dict(config),
                          "interrupted": interrupted, "outputs": files}))
    elif not args.csv:
        print(f"{frames} frames in {elapsed:.3f} s: {fps:.1f} frames/s overall, {process_fps:.1f} frames/s "
              f"in the pipeline ({backend.name})" + (" [interrupted]" if interrupted else ""))
        for f in files.values():
            print(f"wrote {f}")
    return 130 if interrupted else 0


def _progress(total: int | None, disable: bool):  # noqa: ANN202 - tqdm's type is not worth importing here
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", file=sys.stderr, disable=disable, leave=False)
