"""The ``--backend`` spelling of :mod:`plazer.devices`: the same registry under its former names.

``backends.get(name).run(frame, config)`` keeps working for callers written against it; new code imports
:mod:`plazer.devices` (``get``, :class:`~plazer.devices.DeviceRef`, :class:`~plazer.devices.FrameResult`).
"""

from __future__ import annotations

from .devices import _REGISTRY, DeviceKind, FrameResult, available, get, names, register, usages  # noqa: F401

__all__ = ["Backend", "BackendResult", "get", "available", "names", "usages", "register"]

Backend = DeviceKind  # (name, description, run, available, priority), as before
BackendResult = FrameResult
# ``_REGISTRY`` is the same dict as plazer.devices': swapping an entry here swaps it in the one registry.
