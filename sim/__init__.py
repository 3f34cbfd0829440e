"""Full-system simulation of the PLazeR SoC (installed as :mod:`plazer.sim`)."""
