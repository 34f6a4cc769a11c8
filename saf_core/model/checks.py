"""Type checks of the model objects shared by every entry point.

They sit above :mod:`saf_core.model.chain` and :mod:`saf_core.model.forcing` (which they import),
so :mod:`saf_core._util.validation` stays a leaf module of plain argument checks.
"""
from __future__ import annotations

from .._util.validation import ArgumentTypeError
from .chain import Chain
from .forcing import HeavisideForcing, SignForcing


def check_chain(chain, name: str = "chain"):
    """``chain`` must be a :class:`saf_core.Chain`."""
    if not isinstance(chain, Chain):
        raise ArgumentTypeError(f"`{name}` must be a saf_core.Chain, got {type(chain).__name__}")
    return chain


def check_forcing(forcing, name: str = "forcing"):
    """``forcing`` must be a :class:`~saf_core.SignForcing` or :class:`~saf_core.HeavisideForcing`."""
    if not isinstance(forcing, (SignForcing, HeavisideForcing)):
        raise ArgumentTypeError(f"`{name}` must be a SignForcing or HeavisideForcing, "
                        f"got {type(forcing).__name__}")
    return forcing


def check_chain_forcing(chain, forcing, chain_name: str = "chain"):
    """Both checks above, in the order of the usual signature ``(chain, forcing)``."""
    check_chain(chain, chain_name)
    check_forcing(forcing)
