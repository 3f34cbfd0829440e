"""PLazeR: an open planar laser rangefinder.

The package holds the spec every part derives from (:mod:`plazer.spec`), the bit-exact reference model
(:mod:`plazer.model`), the scene renderer, ranging, calibration, host drivers and the ``plazer`` CLI.  The
gateware is the subpackage :mod:`plazer.gateware` and the full-system simulation :mod:`plazer.sim`.
"""

__version__ = "0.1.0"
