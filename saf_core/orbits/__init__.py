"""Exact periodic orbits of the switched chain (issue #18).

Between switches the chain is linear, so its limit cycles, their monodromy matrices
and Floquet multipliers are computed exactly from matrix exponentials and saltation
matrices -- the exact counterpart of the averaged stability statements (Tables 1-3).

* :mod:`.flow` -- segment flows from the simulator's eigen-decompositions;
* :mod:`.relay` -- the relay's symmetric two-switch cycles in closed form;
* :mod:`.shooting` -- orbits with any number of switches, both forcings;
* :mod:`.floquet` -- monodromy, saltation matrices, multipliers;
* :mod:`.events` -- admissibility (proven on the exact flow) and grazing;
* :mod:`.orbit` -- ``periodic_orbit``, ``periodic_orbits``, ``exact_stability_code``;
* :mod:`.continuation` -- ``continue_orbit``, ``exact_threshold``;
* :mod:`.maps` -- ``exact_stability_map``.

The public names are re-exported flat from :mod:`saf_core`.
"""
