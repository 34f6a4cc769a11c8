"""Modal amplitudes of exact runs started on a locked state of the resonant flow."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .._util.validation import as_finite_scalar
from ..resonance.locked import LockedState
from ..model.chain import Chain
from ..simulation.simulate import modal_amplitudes, simulate


def simulated_amplitudes(chain: Chain, forcing, state: LockedState, decay_times: float = 30.0,
                         factors=None, window: float = 0.1) -> np.ndarray:
    """Modal amplitudes of an exact run (:func:`saf_core.simulate`) started on ``state``,
    averaged over the last ``window`` share of ``decay_times`` slowest decay times.

    ``factors`` (n,) scales the starting amplitudes (a small push off the state).
    """
    if factors is not None:
        state = replace(state, amplitudes=state.amplitudes * np.asarray(factors, dtype=float))
    x, v = state.initial_state(chain)
    T = as_finite_scalar(decay_times, "decay_times") / float(np.min(chain.decay_rates))
    res = simulate(chain, forcing, x, v, (0.0, T), t_eval=np.linspace((1 - window) * T, T, 2000))
    if not res.success:
        raise ValueError(f"`state`: the run did not finish ({res.message})")
    return modal_amplitudes(res, chain).mean(axis=1)
