"""The Verilator build cache: where it lives, interrupted builds, and concurrent builds of the same RTL.

:func:`cached_build` is the part of :func:`plazer.sim.verilator_soc.build` that owns the folders and the
lock; these tests give it a fake ``produce`` step, so they need neither Verilator nor a compiler.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from plazer.sim import verilator_soc as vb


def test_cache_dir_precedence(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("PLAZER_CACHE", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert vb.cache_dir() == tmp_path / "home" / ".cache" / "plazer"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")  # the XDG spec: relative paths are invalid
    assert vb.cache_dir() == tmp_path / "home" / ".cache" / "plazer"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert vb.cache_dir() == tmp_path / "xdg" / "plazer"
    monkeypatch.setenv("PLAZER_CACHE", str(tmp_path / "own"))
    assert vb.cache_dir() == tmp_path / "own"


def produce_lib(tmp: Path) -> None:
    (tmp / "big.o").write_bytes(b"\0" * 1000)
    (tmp / "lib.so").write_text("built")


def test_a_build_is_renamed_into_place_and_then_reused(tmp_path: Path) -> None:
    d, cached = vb.cached_build(tmp_path, "k1", produce_lib, done="lib.so")
    assert not cached and (d / "lib.so").read_text() == "built" and d == tmp_path / "k1"
    calls = []
    d2, cached = vb.cached_build(tmp_path, "k1", lambda p: calls.append(p), done="lib.so")
    assert cached and d2 == d and not calls
    assert not list(tmp_path.glob("build-*"))


@pytest.mark.parametrize("exc", [KeyboardInterrupt, vb.BuildError])
def test_an_interrupted_build_leaves_nothing(tmp_path: Path, exc: type[BaseException]) -> None:
    def produce(tmp: Path) -> None:
        (tmp / "half.o").write_bytes(b"\0" * 1000)
        raise exc("stopped")

    with pytest.raises(exc):
        vb.cached_build(tmp_path, "k2", produce, done="lib.so")
    assert not list(tmp_path.glob("build-*")) and not (tmp_path / "k2").exists()


def test_a_killed_builds_folder_is_removed_by_the_next_build(tmp_path: Path) -> None:
    (tmp_path / "build-k3").mkdir()  # what kill -9 leaves: a folder, and a lock nobody holds
    (tmp_path / "build-k3" / "half.o").write_bytes(b"\0")
    (tmp_path / "build-old").mkdir()  # another key's dead build
    vb.cached_build(tmp_path, "k3", produce_lib, done="lib.so")
    assert not list(tmp_path.glob("build-*"))


def test_concurrent_builds_of_the_same_rtl_wait_for_each_other(tmp_path: Path) -> None:
    runs: list[float] = []
    results: list[tuple[Path, bool]] = []

    def slow(tmp: Path) -> None:
        runs.append(time.monotonic())
        time.sleep(0.3)
        produce_lib(tmp)

    def one() -> None:
        results.append(vb.cached_build(tmp_path, "k4", slow, done="lib.so"))

    threads = [threading.Thread(target=one) for _ in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(runs) == 1  # one build; the others waited for its lock and reused it
    assert sorted(c for _, c in results) == [False, True, True]
    assert {d for d, _ in results} == {tmp_path / "k4"}


def test_a_busy_build_folder_is_not_pruned(tmp_path: Path) -> None:
    """While one process builds key A, another finishing key B must not remove A's working folder."""
    started, release = threading.Event(), threading.Event()

    def held(tmp: Path) -> None:
        started.set()
        release.wait(5)
        produce_lib(tmp)

    th = threading.Thread(target=lambda: vb.cached_build(tmp_path, "kA", held, done="lib.so"))
    th.start()
    started.wait(5)
    vb.cached_build(tmp_path, "kB", produce_lib, done="lib.so")
    assert (tmp_path / "build-kA").exists()
    release.set()
    th.join()
    assert (tmp_path / "kA" / "lib.so").exists()
