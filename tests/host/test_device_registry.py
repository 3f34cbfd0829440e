"""One registry resolves every --device string (--backend is the same option under its older name)."""

from __future__ import annotations

import numpy as np
import pytest

from plazer import devices, model
from plazer.errors import ConfigError


@pytest.mark.parametrize("text,name,arg", [
    ("model", "model", None), ("amaranth", "amaranth", None), ("verilator", "verilator", None),
    ("pipeline", "pipeline", None),
    ("serial:/dev/ttyUSB0", "serial", "/dev/ttyUSB0"), ("serial:/dev/ttyUSB0@115200", "serial", "/dev/ttyUSB0@115200"),
    ("uio:/dev/uio3", "uio", "/dev/uio3"), ("mem:0xFF200000", "mem", "0xFF200000"), ("mem", "mem", "0xff200000"),
    ("kmod:/dev/plazer", "kmod", "/dev/plazer"), ("kmod", "kmod", "/dev/plazer"),
])
def test_every_documented_string_resolves(text: str, name: str, arg: str | None) -> None:
    if name == "verilator" and "verilator" not in devices.available():
        pytest.skip("the verilator device is not installed here")
    ref = devices.get(text)
    assert (ref.name, ref.arg, ref.text) == (name, arg, text)
    assert ref.has_registers == (name not in ("model", "pipeline"))


@pytest.mark.parametrize("text,msg", [
    ("bogus", "unknown device 'bogus'; choose from"), ("model:x", "takes no argument"),
    ("serial", r"needs an argument: serial:PORT\[@BAUD\]"), ("uio", "needs an argument"),
])
def test_bad_strings_are_config_errors(text: str, msg: str) -> None:
    with pytest.raises(ConfigError, match=msg):
        devices.get(text)


@pytest.mark.parametrize("text,msg", [("serial:/dev/ttyUSB0@fast", "baud rate must be an integer"),
                                      ("mem:somewhere", "physical address"),
                                      ("serial:@9600", "expected serial:PORT")])
def test_bad_arguments_fail_when_opened(text: str, msg: str) -> None:
    with pytest.raises(ConfigError, match=msg):
        devices.get(text).open()


def test_model_has_no_registers() -> None:
    with pytest.raises(ConfigError, match="has no registers"):
        devices.get("model").open()


def test_usages_list_every_form() -> None:
    assert {"model", "amaranth", "serial:PORT[@BAUD]", "uio:/dev/uioN", "mem:0xADDR", "kmod:/dev/plazer"} <= set(
        devices.usages())


def test_default_is_the_best_available() -> None:
    best = devices.get()
    assert best.name == devices.available()[0]
    assert devices.get(registers=True).has_registers


def test_a_device_with_registers_runs_frames_through_the_driver() -> None:
    """Kinds without their own runner (serial:, uio:, mem:) process frames with the ordinary driver over the
    transport they open, kept open from one frame to the next; here the transport is the simulated SoC."""
    from plazer.sim.amaranth_soc import AmaranthTransport

    opened = []

    def open_(arg: str | None, **options: object) -> AmaranthTransport:
        opened.append(arg)
        return AmaranthTransport(taps=3, max_width=8, max_height=6, fifo_depth=16)

    ref = devices.DeviceRef(devices.DeviceKind("test", "a simulated SoC", usage="test:ARG", open=open_),
                            "x", "test:x")
    rng = np.random.default_rng(5)
    cfg = model.Config.from_sigma(0.8, 3, threshold=30, min_weight=1)
    try:
        for seed in range(2):
            frame = rng.integers(0, 40, size=(6, 8, 3), dtype=np.uint8)
            frame[2 + seed, :, 0] = 250
            r = ref.run(frame, cfg)
            assert r.stats["bit_exact"] and r.positions == model.process(frame, cfg)
            assert r.stats["device"] == "test:x" and r.stats["frame_count"] == seed + 1
    finally:
        ref.close()
    assert opened == ["x"]  # one transport for both frames
