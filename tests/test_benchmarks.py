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
    assert "| plazer.model, all segments (bit-exact) |" in benchmarks.markdown(result)
