"""Where a frame gets processed: the registry of backends the CLI's ``--backend`` chooses from.

A backend turns one RGB888 frame and a :class:`plazer.model.Config` into :class:`plazer.model.Positions`
plus a few facts about the run (cycles, whether it matched the model, ...).  The NumPy model is always here;
the gateware backends (the pipeline in Amaranth's simulator, the simulated SoC, later real hardware) register
themselves from their own modules, so the CLI never has to know them by name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError
from .model import Config, Positions, process

__all__ = ["BackendResult", "Backend", "register", "get", "available", "names"]


@dataclass
class BackendResult:
    """Positions of one frame and what the backend measured while making them."""

    positions: Positions
    stats: dict = field(default_factory=dict)  # e.g. cycles, pixels, bit_exact, wall_s


@dataclass(frozen=True)
class Backend:
    name: str
    description: str
    run: Callable[[np.ndarray, Config], BackendResult]
    available: Callable[[], bool] = lambda: True
    priority: int = 0  # highest available one is the default


_REGISTRY: dict[str, Backend] = {}

# Modules that register gateware backends when imported; a missing module just means that backend is absent.
_PLUGIN_MODULES = ("plazer.sim.backends",)


def register(backend: Backend) -> Backend:
    _REGISTRY[backend.name] = backend
    return backend


def _load_plugins() -> None:
    for mod in _PLUGIN_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if not (e.name and mod.startswith(e.name)):
                raise


def names() -> list[str]:
    _load_plugins()
    return sorted(_REGISTRY, key=lambda n: -_REGISTRY[n].priority)


def available() -> list[str]:
    return [n for n in names() if _REGISTRY[n].available()]


def get(name: str | None = None) -> Backend:
    """The named backend, or the best available one when ``name`` is None."""
    _load_plugins()
    if name is None:
        return _REGISTRY[available()[0]]
    if name not in _REGISTRY:
        raise ConfigError(f"unknown backend {name!r}; choose from {', '.join(names())}")
    b = _REGISTRY[name]
    if not b.available():
        raise ConfigError(f"backend {name!r} is not available on this machine")
    return b


def _run_model(frame: np.ndarray, config: Config) -> BackendResult:
    return BackendResult(positions=process(frame, config), stats={"bit_exact": True})


register(Backend("model", "bit-exact NumPy reference model (plazer.model)", _run_model, priority=0))
