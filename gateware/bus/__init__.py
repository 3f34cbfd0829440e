"""The SoC's internal bus: Wishbone B4 classic, 32-bit data, word addresses (see docs/architecture.md)."""

from .wishbone import Decoder, RegisterSlice, Signature, UnmappedResponder

__all__ = ["Signature", "Decoder", "UnmappedResponder", "RegisterSlice"]
