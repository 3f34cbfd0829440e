"""The ``--backend`` spelling of :mod:`plazer.devices`: the same registry under its former names.

``backends.get(name).run(frame, config)`` keeps working for callers written against it; new code imports
:mod:`plazer.devices` (``get``, :class:`~plazer.devices.DeviceRef`, :class:`~plazer.devices.FrameResult`).
"""

from __future__ import annotations

from .devices import DeviceRef, FrameResult, available, get, names, usages

__all__ = ["Backend", "BackendResult", "get", "available", "names", "usages"]

Backend = DeviceRef
BackendResult = FrameResult
