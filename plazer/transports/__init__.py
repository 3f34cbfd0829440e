"""Transports the host driver talks to a PLazeR SoC over (serial UART bridge, ...)."""
