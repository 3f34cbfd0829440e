"""Board tops: the SoC wrapped with each board's clocking, host link and status LEDs."""
