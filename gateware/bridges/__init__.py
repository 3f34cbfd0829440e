"""Bridges from the outside world onto the SoC's internal bus: a framed UART protocol and the HPS AXI3 port."""
