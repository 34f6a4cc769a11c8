"""Study sizes of the book's notebooks, for the paper build and for the quick preview.

Every notebook has a ``FIDELITY`` parameter: ``"paper"`` (``make book``) runs the studies
at the sizes the pages are written for, ``"ci"`` (``make book FIDELITY=ci``, the test
build) at sizes that run in minutes.  The two sets of sizes live here, apart from the
pages, so that a reader sees names (``N_ICS``) and the prose states the values the build
used (glued from the notebook), not a table of alternatives.
"""
from __future__ import annotations

#: ``{notebook: {name: (ci value, paper value)}}``.
STUDY_SIZES = {
    "03_two_dof": {"N_ICS": (40, 1000), "N_FRAMES": (12, 25), "N_LOCUS": (40, 150)},
    # Q_FRAMES: the slider frames cover the map's range, 0.2 < q < 3.5, with the thresholds
    "04_three_dof": {"N_ICS": (40, 1000), "N_MAP": (120, 400), "N_RESIMULATE": (1, 10),
                     "Q_FRAMES": ((0.3, 0.5, 1.0, 1.5, 2.0, 3.5),
                                  (0.2, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.5, 1.8, 2.0, 2.2, 2.6,
                                   3.0, 3.5))},
    # QT_FRAMES: threshold 1 to threshold 2, in steps of 0.05 where the bistable band crosses
    "05_heaviside_4dof": {"N_ICS": (40, 1000), "N_MAP": (100, 300), "N_RESIMULATE": (1, 8),
                          "QT_FRAMES": ((1.0, 1.3, 1.5, 1.7, 2.0),
                                        (1.0, 1.1, 1.2, 1.3, 1.35, 1.4, 1.45, 1.5, 1.55, 1.6,
                                         1.65, 1.7, 1.8, 1.9, 2.0))},
    "06_appendices": {"N_ICS": (40, 1000), "T_END": (5000.0, 10000.0)},
    "07_beyond": {"N_ICS": (24, 500), "N_CHAINS": (2, 6),
                  "SCALES": ((2.0, 1.0, 0.5, 0.25), (2.0, 1.0, 0.5, 0.25, 0.125, 0.0625))},
    "08_near_resonance": {
        "REGION_RATIOS": ((1.03, 1.05, 1.08, 1.12),
                          (1.025, 1.03, 1.04, 1.05, 1.065, 1.08, 1.1, 1.12, 1.16, 1.2)),
        "SLIDER_RATIOS": ((1.03, 1.05, 1.1), (1.03, 1.04, 1.05, 1.065, 1.08, 1.1, 1.15, 1.2)),
        "N_Q": (10, 30)},
    # MODEn_OFFSETS: designed distances d beyond Table 1's thresholds (q = 2 + d, 0.5 + d)
    "09_exact_orbits": {"MODE1_OFFSETS": ((0.006, 0.025, 0.1),
                                          (0.0015, 0.003, 0.006, 0.0125, 0.025, 0.05, 0.1)),
                        "MODE2_OFFSETS": ((0.0007, 0.0028),
                                          (0.0002, 0.0004, 0.0007, 0.0014, 0.0028)),
                        "SLIDER_BETAS": ((0.01, 0.04), (0.005, 0.01, 0.02, 0.04)),
                        "N_Q": (9, 31), "MAP_STRIDE": (3, 1)},
}
FIDELITIES = ("ci", "paper")


def study_sizes(notebook: str, fidelity: str, *names: str):
    """The sizes ``names`` of ``notebook``'s studies at ``fidelity`` (one value, or a
    tuple for several names; tuples of grid values come back as lists).

    Examples
    --------
    >>> from saf_core.book.fidelity import study_sizes
    >>> study_sizes("03_two_dof", "paper", "N_ICS")
    1000
    >>> study_sizes("03_two_dof", "ci", "N_ICS", "N_LOCUS")
    (40, 40)
    >>> study_sizes("03_two_dof", "draft", "N_ICS")
    Traceback (most recent call last):
    ...
    ValueError: `fidelity` must be one of ('ci', 'paper'), got 'draft'
    """
    if fidelity not in FIDELITIES:
        raise ValueError(f"`fidelity` must be one of {FIDELITIES}, got {fidelity!r}")
    if notebook not in STUDY_SIZES:
        raise ValueError(f"`notebook` {notebook!r} has no study sizes; known: {sorted(STUDY_SIZES)}")
    sizes = STUDY_SIZES[notebook]
    unknown = [n for n in names if n not in sizes]
    if unknown or not names:
        raise ValueError(f"`names` must be among {sorted(sizes)} for {notebook!r}, got {names!r}")
    pick = FIDELITIES.index(fidelity)
    values = [sizes[n][pick] for n in names]
    values = [list(v) if isinstance(v, tuple) else v for v in values]
    return values[0] if len(values) == 1 else tuple(values)
