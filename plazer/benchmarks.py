"""Model benchmark: the bit-exact NumPy model against the OpenCV pipeline a user would write, in one run.

The OpenCV side is the fastest plain version of the same idea: ``cv2.GaussianBlur`` on the laser channel,
``cv2.threshold(..., THRESH_TOZERO)`` and the column centroid as one float32 matrix product.  It is not
bit-exact with anything (float rounding, OpenCV's own border rule); it is the speed a user gives up nothing to
get, so the ratio says what exactness costs.  Both run on the same frames, interleaved, and the median of many
repetitions is reported so a busy machine skews both sides alike.

``docs/benchmarks.md`` is shared by several benchmarks; :func:`update_section` replaces one ``## `` section
and leaves the others alone.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from . import model, spec

SECTION = "## Reference model vs OpenCV"


def machine_description() -> str:
    """One line naming the machine, for every benchmark table."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"OpenCV {cv2.__version__}"
    )


def commit_description(cwd: Path | str | None = None) -> str:
    """The checkout's commit (12 hex digits, and whether tracked files differ from it), for every benchmark
    section: a table is only reproducible from the tree that made it.  ``unknown`` outside a git checkout."""
    try:
        sha = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True,
                             check=True, cwd=cwd).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=cwd).stdout.strip()
        return sha + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def update_section(path: Path | str, heading: str, body: str) -> None:
    """Replace (or append) the section starting with ``heading`` in a Markdown file, written whole (a copy
    renamed over it), so a run interrupted while writing leaves the other benchmarks' sections as they were."""
    from .outputs import OutputFile

    path = Path(path)
    header = "# Benchmarks\n\nEvery number here was measured by the command named in its section.\n"
    text = path.read_text() if path.exists() else header
    block = f"{heading}\n\n{body.strip()}\n"
    pattern = re.compile(rf"^{re.escape(heading)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: block + "\n", text, count=1)
    else:
        text = text.rstrip("\n") + "\n\n" + block
    with OutputFile(path, "--write") as out:
        out.path.write_text(text.rstrip("\n") + "\n", encoding="utf-8")
        out.commit()


def bench_frames(n: int = 4, seed: int = 0) -> list[np.ndarray]:
    """640x480 demo-scene frames (different noise seeds): a real laser line over texture, with a reflection."""
    from . import scene

    return [scene.render_demo(seed=seed + i).frame for i in range(n)]


def opencv_pipeline(taps: int, sigma: float, threshold: int, min_weight: int) -> Callable[[np.ndarray], np.ndarray]:
    """The plain OpenCV column-centroid pipeline with the same channel, kernel size, sigma and threshold."""
    idx = np.arange(spec.DEFAULT_GEOMETRY.max_height, dtype=np.float32)

    def run(frame: np.ndarray) -> np.ndarray:
        blurred = cv2.GaussianBlur(frame[:, :, 0], (taps, taps), sigma)
        _, w = cv2.threshold(blurred, threshold, 255, cv2.THRESH_TOZERO)
        wf = w.astype(np.float32)
        s0 = wf.sum(axis=0)
        s1 = idx[: wf.shape[0]] @ wf
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(s0 >= max(1, min_weight), s1 / s0, np.nan)

    return run


def _time(fn: Callable[[np.ndarray], object], frames: list[np.ndarray], reps: int) -> list[float]:
    out = []
    for _ in range(reps):
        for f in frames:
            t = time.perf_counter()
            fn(f)
            out.append(time.perf_counter() - t)
    return out


def run_bench(reps: int = 30, frames: list[np.ndarray] | None = None) -> dict:
    """Time model (both segment modes) and OpenCV, interleaved; check the model stayed bit-exact."""
    frames = frames or bench_frames()
    sigma, taps = spec.DEFAULT_SIGMA, spec.DEFAULT_TAPS
    cfg_all = model.Config.from_sigma(sigma, taps, segment_mode=spec.SegmentMode.ALL)
    cfg_strong = model.Config.from_sigma(sigma, taps, segment_mode=spec.SegmentMode.STRONGEST)
    ocv = opencv_pipeline(taps, sigma, cfg_all.threshold, cfg_all.min_weight)
    def strongest_in_numpy(f: np.ndarray) -> object:
        """The fast path as it runs where plazer._kernels is not built."""
        built, model._kernels = model._kernels, None
        try:
            return model.process(f, cfg_strong)
        finally:
            model._kernels = built

    fns = {
        "model": lambda f: model.process(f, cfg_all),
        "model_strongest": lambda f: model.process(f, cfg_strong),
        "model_strongest_numpy": strongest_in_numpy,
        "opencv": ocv,
    }
    for fn in fns.values():  # warm caches and OpenCV's thread pool before timing
        fn(frames[0])
    samples: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(reps):  # interleave so load changes hit every contender alike
        for k, fn in fns.items():
            samples[k] += _time(fn, frames, 1)
    ms = {k: statistics.median(v) * 1e3 for k, v in samples.items()}
    exact = all(
        fn(f) == model.process_reference(f, c) for f in frames[:1]
        for fn, c in ((fns["model"], cfg_all), (fns["model_strongest"], cfg_strong),
                      (strongest_in_numpy, cfg_strong))
    )
    return {
        "model_ms": round(ms["model"], 3),
        "model_strongest_ms": round(ms["model_strongest"], 3),
        "model_strongest_numpy_ms": round(ms["model_strongest_numpy"], 3),
        "opencv_ms": round(ms["opencv"], 3),
        "ratio": round(ms["model"] / ms["opencv"], 3),
        "ratio_strongest": round(ms["model_strongest"] / ms["opencv"], 3),
        "ratio_strongest_numpy": round(ms["model_strongest_numpy"] / ms["opencv"], 3),
        # strongest segment runs its inner loops compiled (plazer._kernels) where they are built
        "kernels": "compiled" if model._kernels is not None else "numpy",
        "bit_exact": bool(exact),
        "frames": len(frames),
        "frame_size": f"{frames[0].shape[1]}x{frames[0].shape[0]}",
        "repetitions": reps,
        "taps": taps,
        "sigma": sigma,
        "opencv_threads": cv2.getNumThreads(),
        "load_average": round(os.getloadavg()[0], 2),  # the machine may be shared: say how busy it was
    }


def markdown(result: dict) -> str:
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    strongest = f"{result['model_strongest_ms']} | {result['ratio_strongest']:.2f}x"
    numpy_only = f"{result['model_strongest_numpy_ms']} | {result['ratio_strongest_numpy']:.2f}x"
    return f"""Measured {now} on {machine_description()} by `nox -s bench` (`plazer bench`).
Median per 640x480 frame over {result['repetitions']} x {result['frames']} frames, K = {result['taps']},
sigma = {result['sigma']}, contenders interleaved in one process (1-min load average {result['load_average']} at the
end of the run: on a shared machine the interleaving exposes every contender to the same load, so the ratios hold
better than the absolute times).

| pipeline | ms / frame | vs OpenCV |
|---|---|---|
| OpenCV (GaussianBlur + THRESH_TOZERO + float32 matmul centroid, not exact) | {result['opencv_ms']} | 1.00 |
| plazer.model, all segments (bit-exact) | {result['model_ms']} | {result['ratio']:.2f}x |
| plazer.model, strongest segment (bit-exact; inner loops: {result['kernels']}) | {strongest} |
| plazer.model, strongest segment, NumPy only (bit-exact; where plazer._kernels is not built) | {numpy_only} |

Model bit-exact with the plain spec transcription on these frames: {result['bit_exact']}.
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m plazer.benchmarks", description=__doc__.split("\n")[0])
    p.add_argument("--write", metavar="FILE", help="update this Markdown file's model section")
    p.add_argument("--reps", type=int, default=30)
    args = p.parse_args(argv)
    result = run_bench(reps=args.reps)
    print(json.dumps(result))
    if args.write:
        update_section(args.write, SECTION, markdown(result))
        print(f"wrote {SECTION!r} to {args.write}", file=sys.stderr)
    return 0 if result["bit_exact"] else 1


if __name__ == "__main__":
    sys.exit(main())
