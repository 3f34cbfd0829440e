"""PLazeR gateware (installed as :mod:`plazer.gateware`): the streaming laser-line pipeline and its SoC."""
