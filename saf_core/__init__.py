"""saf_core: self-excited oscillations of spring-mass chains under discontinuous forcing.

Companion package to Choudhury & Ganesh, *Self-excited oscillations in
multi-degree-of-freedom systems subjected to discontinuous forcing*.
Public science names are re-exported here; see the submodules for details.  Book
plumbing (recorded values, static sliders) lives apart in :mod:`saf_core.book`.
"""
from .model.chain import AveragingValidityWarning, Chain
from .model.forcing import HeavisideForcing, SignForcing
from .averaging.slowflow import SlowFlow, SlowFlowTrajectory
from .averaging.axial import axial_amplitudes, axial_eigenvalues, heaviside_delta_hat, heaviside_sdof_rhs
from .averaging.critical import (
    CriticalPoint,
    CriticalPoints,
    amplitude_bounds,
    axial_points,
    axial_stability,
    find_critical_points,
    mixed_mode_ratio,
    mixed_points,
    out_of_plane_eigenvalue,
    planar_saddle_eigenvalue_ratio,
    saddle_function,
    trivial_point,
)
from .averaging.maps import (
    StabilityMap,
    q_matrix_from_q,
    stability_code_from_q,
    stability_code_from_q_tilde,
    stability_map_q,
    stability_map_q_tilde,
)

__all__ = [
    "AveragingValidityWarning", "Chain", "HeavisideForcing", "SignForcing",
    "SlowFlow", "SlowFlowTrajectory",
    "CriticalPoint", "CriticalPoints", "amplitude_bounds", "axial_amplitudes", "axial_eigenvalues", "axial_points",
    "axial_stability", "find_critical_points", "heaviside_delta_hat", "heaviside_sdof_rhs",
    "planar_saddle_eigenvalue_ratio", "mixed_mode_ratio", "mixed_points",
    "out_of_plane_eigenvalue", "saddle_function", "stability_code", "trivial_point",
    "StabilityMap", "q_matrix_from_q", "stability_code_from_q", "stability_code_from_q_tilde",
    "stability_map_q", "stability_map_q_tilde",
]
from .design.search import DesignError
from .design.targets import design_for_q, design_for_q_tilde
from .model.spectral import chain_for_q, chain_for_q_tilde, chain_from_spectrum

__all__ += ["DesignError", "design_for_q", "design_for_q_tilde",
            "chain_for_q", "chain_for_q_tilde", "chain_from_spectrum"]
from . import plotting

__all__ += ["plotting"]
from .resonance.flow import ResonantSlowFlow
from .resonance.locked import LockedState, ResonantTrajectory
from .resonance.screen import (NearResonance, near_resonances, resonance_clusters,
                               resonant_stability_code, stability_code)
from .resonance.two_dof import two_dof_chain

__all__ += ["LockedState", "NearResonance", "ResonantSlowFlow", "ResonantTrajectory",
            "near_resonances", "resonance_clusters", "resonant_stability_code",
            "two_dof_chain"]
from .simulation.simulate import SimulationResult, modal_amplitudes, simulate
from .simulation.basins import (BasinResult, BasinSettings, InitialConditions, basin_fractions,
                                sample_initial_conditions)
from .simulation.labellers import LimitCycleLabeller, LockedCycleLabeller, label_attractor

__all__ += ["SimulationResult", "modal_amplitudes", "simulate", "BasinResult", "BasinSettings",
            "InitialConditions", "LimitCycleLabeller", "LockedCycleLabeller", "basin_fractions",
            "label_attractor",
            "sample_initial_conditions"]
from .studies.sweeps import BasinStudy, CodeStudy, ChainFromQ, ChainFromQTilde, read_store, sweep
from .studies.store import StoreError

__all__ += ["BasinStudy", "CodeStudy", "ChainFromQ", "ChainFromQTilde", "read_store", "sweep",
            "StoreError"]
from .studies.simulated_maps import MapCellStudy, MapSettings, read_map, simulated_map

__all__ += ["MapCellStudy", "MapSettings", "read_map", "simulated_map"]
from .orbits.orbit import (NoOrbitError, PeriodicOrbit, PeriodicOrbits, exact_stability_code,
                           periodic_orbit, periodic_orbits)
from .orbits.continuation import OrbitBranch, StabilityChange, continue_orbit, exact_threshold
from .orbits.maps import exact_stability_map

__all__ += ["NoOrbitError", "OrbitBranch", "PeriodicOrbit", "PeriodicOrbits", "StabilityChange",
            "continue_orbit", "exact_stability_code", "exact_stability_map", "exact_threshold",
            "periodic_orbit", "periodic_orbits"]
from .studies.cluster import ClusterError, SchedulerLost, connect_scheduler

__all__ += ["ClusterError", "SchedulerLost", "connect_scheduler"]
