"""PLazeR gateware (installed as :mod:`plazer.gateware`): the streaming laser-line pipeline and its SoC.

Public components (see docs/gateware.md): :class:`PlazerSoC` (the bus peripheral, docs/architecture.md),
:class:`LaserLinePipeline`, :class:`ResultsBuffer`, the stages
in :mod:`plazer.gateware.stages`, and the stream/register layouts in :mod:`plazer.gateware.layouts`.
"""

from .layouts import (
    INDEX_BITS,
    Axis,
    ChannelWeightsLayout,
    ConfigLayout,
    ErrorLayout,
    PixelLayout,
    ResultLayout,
)
from .pipeline import LaserLinePipeline
from .results import ResultsBuffer
from .soc import PlazerSoC
from .stages import (
    ColumnCentroid,
    Divider,
    Framer,
    HorizontalBlur,
    Intensity,
    RowCentroid,
    VerticalBlur,
    Weight,
)

__all__ = [
    "PlazerSoC",
    "LaserLinePipeline",
    "ResultsBuffer",
    "PixelLayout",
    "ConfigLayout",
    "ChannelWeightsLayout",
    "ResultLayout",
    "ErrorLayout",
    "Axis",
    "INDEX_BITS",
    "Framer",
    "Intensity",
    "VerticalBlur",
    "HorizontalBlur",
    "Weight",
    "ColumnCentroid",
    "RowCentroid",
    "Divider",
]
