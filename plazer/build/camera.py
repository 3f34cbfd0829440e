"""The pipeline configuration a camera build runs, made on the host side and handed to the board top.

A camera build has no register that reaches its live chain, so the settings are fixed when the bitstream is
built: the default settings (:class:`plazer.model.Config`; the default Gaussian on no more taps than the
build has) over the sensor's default mode, window 0 the whole frame.  They are made here, not in the RTL, because only host code may turn a model configuration into the
pipeline's configuration value (:func:`plazer.sim.config.config_value`).
"""

from __future__ import annotations

from plazer import model, sensors, spec
from plazer.gateware.boards.camera import largest_frame
from plazer.sim.config import config_value

__all__ = ["camera_config"]


def camera_config(camera: str, taps: int) -> dict:
    """The live chain's configuration value for ``camera`` on a ``taps`` build."""
    sensor = sensors.sensor(camera)
    width, height = sensor.default_mode.frame
    # the default filter, on no more taps than the build has (a 3-tap build runs a 3-tap Gaussian)
    config = model.Config.from_sigma(spec.DEFAULT_SIGMA, min(taps, spec.DEFAULT_TAPS))
    return config_value(config, width, height, taps, units=spec.DEFAULT_WINDOWS,
                        geometry=spec.Geometry(*largest_frame(sensor)))
