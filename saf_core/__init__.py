"""saf_core: self-excited oscillations of spring-mass chains under discontinuous forcing.

Companion package to Choudhury & Ganesh, *Self-excited oscillations in
multi-degree-of-freedom systems subjected to discontinuous forcing*.
Public names are re-exported here; see the submodules for details.
"""
from .chain import AveragingValidityWarning, Chain
from .forcing import HeavisideForcing, SignForcing

__all__ = ["AveragingValidityWarning", "Chain", "HeavisideForcing", "SignForcing"]
