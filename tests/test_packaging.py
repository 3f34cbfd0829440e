"""The release: licence, metadata, one version, and a wheel that holds everything an installed plazer needs."""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = None


def _pyproject() -> dict:
    if tomllib is None:
        pytest.skip("tomllib needs Python 3.11")
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def test_licence_file_matches_the_metadata() -> None:
    text = (REPO / "LICENSE").read_text()
    assert text.startswith("MIT License") and "PLazeR contributors" in text
    assert _pyproject()["project"]["license"] == {"text": "MIT"}


def test_metadata_is_complete() -> None:
    p = _pyproject()["project"]
    assert p["authors"] == [{"name": "PLazeR contributors"}]
    assert p["readme"]["file"] == "README.md"
    assert len(p["keywords"]) >= 5 and "License :: OSI Approved :: MIT License" in p["classifiers"]
    assert p["urls"] and all(u.startswith("https://") for u in p["urls"].values())
    assert re.fullmatch(r"\d+\.\d+\.\d+", p["version"])


def test_every_package_is_in_the_wheel_list() -> None:
    """A package missing from pyproject's list works in a checkout and is absent from a real install."""
    cfg = _pyproject()["tool"]["setuptools"]
    listed = set(cfg["packages"])
    dirs = {v: k for k, v in cfg["package-dir"].items()}  # folder -> package
    found = set()
    for folder, package in dirs.items():
        for init in (REPO / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(REPO / folder)
            found.add(".".join([package, *rel.parts]))
    assert found == listed, f"unlisted: {sorted(found - listed)}, listed but absent: {sorted(listed - found)}"


@pytest.mark.slow
def test_wheel_holds_the_harness_sources_and_the_licence(tmp_path: Path) -> None:
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(REPO)],
                   check=True, timeout=600)
    wheel = next(tmp_path.glob("plazer-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for need in ("plazer/sim/harness/plazer_sim.cpp", "plazer/sim/harness/plazer_sim.h", "plazer/cli.py",
                 "plazer/commands/options.py", "plazer/gateware/soc.py"):
        assert need in names, need
    assert any(n.endswith("LICENSE") and ".dist-info/" in n for n in names)
    assert any(n.startswith("plazer/_kernels.") for n in names), "the model's compiled inner loops"
