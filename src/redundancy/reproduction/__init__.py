"""Reproduce the paper's numbers and figures: ``redundancy reproduce``.

Each experiment of the paper is one module that computes its rows of the
paper-against-computed table and writes its figures.
"""

from .report import Comparison, Reproduction, reproduce

__all__ = ["Comparison", "Reproduction", "reproduce"]
