"""Errors PLazeR raises on bad input.

Every user-facing failure is one of these, so the CLI can print a one-line message naming the problem and exit
non-zero instead of showing a traceback.
"""


class PlazerError(Exception):
    """Base of every error the CLI turns into a one-line message."""


class ConfigError(PlazerError, ValueError):
    """An impossible parameter: even taps, sigma <= 0, threshold out of range, ..."""


class FrameError(PlazerError, ValueError):
    """A frame of the wrong shape, dtype or size."""


class InputFileError(PlazerError, OSError):
    """A file that cannot be read, or is not what it should be (not an image, truncated, ...)."""
