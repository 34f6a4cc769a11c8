"""Exact periodic orbits of the switched chain (issue #18).

Between switches the chain is linear, so its limit cycles, their monodromy matrices
and Floquet multipliers are computed exactly from matrix exponentials and saltation
matrices -- the exact counterpart of the averaged stability statements (Tables 1-3).

* :mod:`.relay` -- the relay's symmetric two-switch cycles in closed form;
* :mod:`.shooting` -- orbits with any number of switches, both forcings;
* :mod:`.floquet` -- monodromy, saltation matrices, multipliers;
* :mod:`.events` -- admissibility (proven on the exact flow) and grazing;
* :mod:`.orbit` -- :func:`periodic_orbit`, :func:`periodic_orbits`,
  :func:`exact_stability_code`;
* :mod:`.continuation` -- :func:`continue_orbit`, :func:`exact_threshold`;
* :mod:`.maps` -- :func:`exact_stability_map`.
"""
from .orbit import (NO_CYCLE, NoOrbitError, PeriodicOrbit, PeriodicOrbits, exact_stability_code,
                    periodic_orbit, periodic_orbits)

from .continuation import OrbitBranch, StabilityChange, continue_orbit, exact_threshold
from .maps import exact_stability_map

__all__ = ["NO_CYCLE", "NoOrbitError", "PeriodicOrbit", "PeriodicOrbits",
           "exact_stability_code", "periodic_orbit", "periodic_orbits",
           "OrbitBranch", "StabilityChange", "continue_orbit", "exact_threshold",
           "exact_stability_map"]
