"""Toolchain runs over the gateware: synthesis, place and route, bitstreams, emitted vendor projects, reports.

:mod:`plazer.gateware` is RTL only; everything that starts yosys, nextpnr, ecppack or Verilator's linter on
it, or reads what they report, lives here.  The CLI verbs ``synth`` and ``build`` are thin wrappers.
"""
