"""Where frames are processed and registers live: the one registry that resolves ``--device`` strings.

A *device* is anything that turns an RGB888 frame and a :class:`plazer.model.Config` into
:class:`plazer.model.Positions`; most also expose the SoC's registers through a
:class:`plazer.device.Transport`.  The strings::

    model                    the NumPy reference model (no registers)
    amaranth                 the SoC in Amaranth's simulator (plazer.sim)
    verilator                the SoC compiled with Verilator (plazer.sim)
    pipeline                 the bare streaming pipeline in Amaranth's simulator (no bus, no registers)
    serial:PORT[@BAUD]       a ULX3S over its UART bridge (default 3000000 baud)
    uio:/dev/uioN            a UIO device's first map (the SoC's register window)
    mem:0xADDR               /dev/mem at a physical address (DE1-SoC lightweight bridge: mem:0xFF200000)
    kmod:/dev/plazer         the kernel module's misc device and its ioctl ABI

``get(name).run(frame, config)`` processes a frame (``windows=[...]`` measures it in windows, each with its
own results in :attr:`FrameResult.windows`); ``get(name).open()`` returns the register transport.
The simulated devices register themselves from :mod:`plazer.sim.devices` when it is importable, so this
module never imports the gateware.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import spec
from .errors import ConfigError
from .model import Config, Positions, process_windows

__all__ = ["FrameResult", "window_results", "DeviceKind", "DeviceRef", "register", "get", "names", "usages",
           "available", "run_on_transport", "DEFAULT_MEM_BASE"]

DEFAULT_MEM_BASE = 0xFF200000  # the DE1-SoC's lightweight HPS-to-FPGA bridge


@dataclass
class FrameResult:
    """Positions of one frame and what the device measured while making them.

    ``windows`` holds one :class:`Positions` per measurement window that was on, in window order (what
    :func:`plazer.model.process_windows` gives); ``positions`` is the whole frame's when no windows were
    asked for, else the first window's."""

    positions: Positions
    stats: dict = field(default_factory=dict)  # e.g. device, cycles, pixels, bit_exact, wall_s
    windows: tuple[Positions, ...] = ()

    def __post_init__(self) -> None:
        if not self.windows:
            self.windows = (self.positions,)


def window_results(windows: Sequence[spec.Window] | None, got: tuple[Positions, ...]) -> FrameResult:
    """A :class:`FrameResult` of per-window positions (stats filled in by the caller)."""
    if windows is None:
        whole = got[0]
        return FrameResult(positions=Positions(whole.columns, whole.rows, whole.frac_bits), windows=got)
    return FrameResult(positions=got[0], windows=got)


Opener = Callable[..., object]  # (argument, **options) -> plazer.device.Transport
#: (device, frame, config, windows) -> result; ``windows`` None: the whole frame, both axes
Runner = Callable[["DeviceRef", np.ndarray, Config, "Sequence[spec.Window] | None"], FrameResult]


@dataclass(frozen=True)
class DeviceKind:
    """One kind of device: the word before the colon of a ``--device`` string."""

    name: str
    description: str
    run: Runner | None = None  # None: frames go through the transport with the ordinary driver
    available: Callable[[], bool] = lambda: True
    priority: int | None = None  # the highest available one is the default; None: never chosen by default
    usage: str = ""  # e.g. "serial:PORT[@BAUD]"; empty: the name alone
    open: Opener | None = None  # None: no registers (the model, the bare pipeline)
    missing: str = "not available on this machine"  # what to install when ``available()`` is False
    default_arg: str | None = None  # used when the string has no ":ARG"
    windows: bool = False  # measures a frame in measurement windows (``run(..., windows=)``)

    @property
    def takes_arg(self) -> bool:
        return ":" in self.usage


class DeviceRef:
    """A resolved ``--device`` string: the kind plus its argument (port, path or address)."""

    def __init__(self, kind: DeviceKind, arg: str | None, text: str) -> None:
        self.kind, self.arg, self.text = kind, arg, text
        self._transport: object | None = None

    @property
    def name(self) -> str:
        return self.kind.name

    @property
    def description(self) -> str:
        return self.kind.description

    @property
    def has_registers(self) -> bool:
        return self.kind.open is not None

    def open(self, **options: object) -> object:
        """A new :class:`plazer.device.Transport` to this device's register window (the caller closes it)."""
        if self.kind.open is None:
            raise ConfigError(f"device {self.text!r} has no registers; use amaranth, verilator, serial:, uio:, "
                              "mem: or kmod:")
        return self.kind.open(self.arg, **options)

    def run(self, frame: np.ndarray, config: Config, windows: Sequence[spec.Window] | None = None) -> FrameResult:
        """Positions of one frame, measured in ``windows`` if given (the transport, if any, stays open for the
        next frame until :meth:`close`)."""
        if windows is not None and not self.kind.windows:
            raise ConfigError(f"device {self.text!r} measures whole frames only; measurement windows need the SoC "
                              "or the model")
        if self.kind.run is not None:
            return self.kind.run(self, frame, config, windows)
        if self._transport is None:
            self._transport = self.open()
        return run_on_transport(self._transport, frame, config, name=self.text, windows=windows)

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def __repr__(self) -> str:
        return f"DeviceRef({self.text!r})"


def run_on_transport(transport: object, frame: np.ndarray, config: Config, *, name: str,
                     windows: Sequence[spec.Window] | None = None) -> FrameResult:
    """One frame through the ordinary driver on an open transport; the positions are compared with the model
    (measured as the device's build measures)."""
    from .device import Device

    dev = Device.open(transport)
    t0 = time.perf_counter()
    cfg = dev.configure(config)
    got = dev.process_windows(frame, windows)
    wall = time.perf_counter() - t0
    st = dev.status()
    h, w = frame.shape[:2]
    want = process_windows(frame, cfg, windows, geometry=dev.info.geometry)
    result = window_results(windows, got)
    result.stats = {
        "device": name, "bit_exact": got == want, "width": w, "height": h,
        "pixels": w * h, "cycles": st.cycles, "stall_cycles": st.stall_cycles, "frame_count": st.frame_count,
        "wall_s": round(wall, 4),
    }
    return result


_REGISTRY: dict[str, DeviceKind] = {}

# Modules that register more devices when imported; a missing module just means those devices are absent.
_PLUGIN_MODULES = ("plazer.sim.devices",)
_loaded = False


def register(kind: DeviceKind) -> DeviceKind:
    _REGISTRY[kind.name] = kind
    return kind


def _load_plugins() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in _PLUGIN_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if not (e.name and mod.startswith(e.name)):
                raise


def _kinds() -> list[DeviceKind]:
    _load_plugins()
    return sorted(_REGISTRY.values(), key=lambda k: (-(k.priority if k.priority is not None else -1), k.name))


def names() -> list[str]:
    """Every kind's name, default candidates first."""
    return [k.name for k in _kinds()]


def usages() -> list[str]:
    """Every accepted form, e.g. ``verilator``, ``serial:PORT[@BAUD]``."""
    return [k.usage or k.name for k in _kinds()]


def available() -> list[str]:
    """Names of the kinds that can be chosen by default here, best first."""
    return [k.name for k in _kinds() if k.priority is not None and k.available()]


def get(name: str | None = None, *, registers: bool = False) -> DeviceRef:
    """Resolve a ``--device`` string; None picks the best available device (with ``registers``: one that has
    a register window)."""
    _load_plugins()
    if name is None:
        for k in _kinds():
            if k.priority is not None and k.available() and (k.open is not None or not registers):
                return DeviceRef(k, k.default_arg, k.name)
        raise ConfigError("no device available")
    text = name.strip()
    word, colon, arg = text.partition(":")
    kind = _REGISTRY.get(word.lower())
    if kind is None:
        raise ConfigError(f"unknown device {name!r}; choose from {', '.join(usages())}")
    if colon and not kind.takes_arg:
        raise ConfigError(f"device {word!r} takes no argument (got {name!r})")
    if not arg:
        if kind.takes_arg and kind.default_arg is None:
            raise ConfigError(f"device {word!r} needs an argument: {kind.usage}")
        arg = kind.default_arg
    if not kind.available():
        raise ConfigError(f"device {word!r} is {kind.missing}")
    return DeviceRef(kind, arg, text)


# ---- the devices this package provides itself -------------------------------------------------------------------
def _run_model(ref: DeviceRef, frame: np.ndarray, config: Config,
               windows: Sequence[spec.Window] | None = None) -> FrameResult:
    result = window_results(windows, process_windows(frame, config, windows))
    result.stats = {"device": "model", "bit_exact": True}
    return result


def serial_address(arg: str) -> tuple[str, int]:
    """``PORT[@BAUD]`` (what follows ``serial:``) as (port, baud); ``ConfigError`` when malformed."""
    from .transports.serial import DEFAULT_BAUD

    port, at, baud = arg.rpartition("@") if "@" in arg else (arg, "", "")
    try:
        rate = int(baud) if at else DEFAULT_BAUD
    except ValueError:
        raise ConfigError(f"serial baud rate must be an integer, got {baud!r} in 'serial:{arg}'") from None
    if rate <= 0 or not port:
        raise ConfigError(f"bad serial device 'serial:{arg}': expected serial:PORT[@BAUD]")
    return port, rate


def _open_serial(arg: str, **options: object) -> object:
    from .transports.serial import SerialTransport

    port, rate = serial_address(arg)
    return SerialTransport(port, baud=rate, **options)


def _open_uio(arg: str, **options: object) -> object:
    from .transports.mmio import UioTransport

    return UioTransport(arg, **options)


def _open_mem(arg: str, **options: object) -> object:
    from .transports.mmio import MemTransport

    try:
        base = int(arg, 0)
    except ValueError:
        raise ConfigError(f"mem: takes a physical address such as 0xFF200000, got {arg!r}") from None
    return MemTransport(base, **options)


def _open_kmod(arg: str, **options: object) -> object:
    from .transports.kmod import KmodTransport

    return KmodTransport(arg, **options)


def _run_kmod(ref: DeviceRef, frame: np.ndarray, config: Config,
              windows: Sequence[spec.Window] | None = None) -> FrameResult:
    if ref._transport is None:
        ref._transport = ref.open()
    return ref._transport.run(frame, config, name=ref.text, windows=windows)


register(DeviceKind("model", "bit-exact NumPy reference model (plazer.model)", run=_run_model, priority=0,
                    windows=True))
register(DeviceKind("serial", "a ULX3S over its UART bridge", usage="serial:PORT[@BAUD]", open=_open_serial,
                    windows=True))
register(DeviceKind("uio", "the SoC's register window through a UIO device", usage="uio:/dev/uioN",
                    open=_open_uio, windows=True))
register(DeviceKind("mem", "the SoC's register window through /dev/mem (DE1-SoC: 0xFF200000)",
                    usage="mem:0xADDR", open=_open_mem, default_arg=hex(DEFAULT_MEM_BASE), windows=True))
register(DeviceKind("kmod", "the kernel module's /dev/plazer and its ioctl ABI", usage="kmod:/dev/plazer",
                    open=_open_kmod, run=_run_kmod, default_arg="/dev/plazer", windows=True))
