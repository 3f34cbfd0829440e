"""The benchmark plumbing: shared docs/benchmarks.md sections and the model-vs-OpenCV run."""

from __future__ import annotations

from pathlib import Path

from plazer import benchmarks


def test_update_section_replaces_only_its_own(tmp_path: Path) -> None:
    doc = tmp_path / "b.md"
    benchmarks.update_section(doc, "## A", "first a")
    benchmarks.update_section(doc, "## B", "only b")
    benchmarks.update_section(doc, "## A", "second a\n\n| x |")
    text = doc.read_text()
    assert text.startswith("# Benchmarks")
    assert "first a" not in text and "second a\n\n| x |" in text and "only b" in text
    assert text.index("## A") < text.index("## B")  # replaced in place, not moved to the end
    assert text.count("## A") == 1


def test_bench_reports_both_sides_and_stays_exact() -> None:
    frames = benchmarks.bench_frames(n=1)
    result = benchmarks.run_bench(reps=2, frames=frames)
    assert result["bit_exact"] is True
    assert result["model_ms"] > 0 and result["opencv_ms"] > 0
    assert abs(result["ratio"] - result["model_ms"] / result["opencv_ms"]) < 0.01
    assert result["frame_size"] == "640x480"
    assert result["kernels"] == "compiled" and result["model_strongest_numpy_ms"] > 0
    text = benchmarks.markdown(result)
    assert "| plazer.model, all segments (bit-exact) |" in text and "NumPy only" in text


def test_synthesis_sweep_builds_each_geometry_once_and_tabulates_it() -> None:
    """The sweep's rows: kernel sizes at the default frame, frame sizes and window counts at 15 taps; the
    default build is in it once however it is asked for, and the table names each row's frame and windows."""
    from plazer.build.synthesis import sweep, table

    builds = sweep([3, 15], [(1920, 1080), (640, 480)], [1, 2])
    assert builds == [(3, 640, 480, 2), (15, 640, 480, 2), (15, 1920, 1080, 2), (15, 640, 480, 1)]
    row = {"taps": 15, "max_width": 1920, "max_height": 1080, "windows": 2, "fmax_mhz": 150.1, "luts": 1,
           "ff": 2, "dsp": 16, "bram": 43, "yosys_s": 1.0, "nextpnr_s": 2.0}
    text = table([row])
    assert "| 15 | 1920x1080 | 2 | 150.1 | 1 | 2 | 16 | 43 | 1.0 | 2.0 |" in text
