"""A chain with prescribed modal data in closed form: the fixed-free chain's inverse
eigenvalue problem, and through it a chain for given ``q`` or ``q~`` without a search.

The averaged flow of eqs. (2) and (12) depends on a chain only through its modal data:
the frequencies ``omega_i`` and the tip entries ``Phi_ni`` of the mass-normalised modes.
In the scaled amplitudes ``A_i/A_i*`` (sign forcing) or ``Phi_ni A_i/x0`` (Heaviside
forcing), with time measured in each mode's decay time ``1/(beta omega_i^2/2)``, it
depends on ``q`` (or ``q~``) alone: the phase averages ``G_i`` are homogeneous of degree
zero in the tip velocity amplitudes ``b_k = Phi_nk omega_k A_k``, and ``b_k/b_1`` at the
single-mode cycles is ``q_1k``.  So a picture of the averaged flow at a ``q`` needs any
chain with that ``q``, not the least skewed one that :func:`saf_core.design_for_q`
searches for (about half a second per 3-DOF design, against a few hundred microseconds
here).

Construction (the classical one for a fixed-free spring-mass chain, see e.g. Gladwell,
*Inverse Problems in Vibration*): the mass-scaled stiffness matrix
``J = M^-1/2 K M^-1/2`` is a Jacobi matrix with eigenvalues ``omega_i^2`` whose unit
eigenvectors have last entries ``sqrt(m_n) Phi_ni``.  Lanczos' recursion on
``diag(omega^2)`` started from those entries returns ``J`` (in reverse order, with full
reorthogonalisation).  Because ``K 1 = k_1 e_1`` for a fixed-free chain, ``M^1/2 1`` is
proportional to ``J^-1 e_1``, which is positive for every such ``J``: the masses follow,
then the stiffnesses from ``K = M^1/2 J M^1/2``.  Every set of distinct positive
frequencies and positive tip entries gives exactly one chain (up to the scale fixed by
``sum_i Phi_ni^2 = 1/m_n``).

Unlike the designer, nothing here bounds the mass or stiffness ratios or keeps the
frequency ratios from integers: these chains are for the averaged flow (the slider
frames of the book); simulate a chain from :func:`saf_core.design_for_q`.
"""
from __future__ import annotations

import numpy as np

from .chain import Chain
from .._util.validation import as_positive_scalar, as_positive_vector

#: Ratio of consecutive default frequencies: for ``n <= 4`` every ratio
#: ``omega_j/omega_i`` (1.55, 2.40, 3.72 and their quotients) lies at least 6.9 % from
#: an integer, so no pair sits on a resonance of either forcing.
DEFAULT_FREQUENCY_STEP = 1.55


def default_frequencies(n: int) -> np.ndarray:
    """``omega_k = DEFAULT_FREQUENCY_STEP**(k - 1)``, ``k = 1..n``."""
    return DEFAULT_FREQUENCY_STEP ** np.arange(n, dtype=float)


def _frequencies(omega, n: int) -> np.ndarray:
    if omega is None:
        return default_frequencies(n)
    omega = as_positive_vector(omega, "omega", length=n)
    if np.any(np.diff(omega) <= 0):
        raise ValueError(f"`omega` must be strictly increasing, got {omega.tolist()}")
    return omega


def chain_from_spectrum(omega, tip, *, beta: float) -> Chain:
    """The fixed-free chain whose natural frequencies are ``omega`` and whose
    mass-normalised modes have the tip entries ``tip``.

    Parameters
    ----------
    omega : sequence of float
        Distinct positive natural frequencies, ascending.
    tip : sequence of float
        Positive tip entries ``Phi_ni`` of the mass-normalised modes; they fix the tip
        mass, ``m_n = 1/sum(tip**2)``.
    beta : float
        Stiffness-proportional damping coefficient (``C = beta K``).

    Returns
    -------
    Chain
        Its ``omega`` and ``tip`` equal the arguments to rounding.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.chain_from_spectrum([1.0, 2.5], [0.6, 0.9], beta=0.02)
    >>> np.allclose(ch.omega, [1.0, 2.5]), np.allclose(ch.tip, [0.6, 0.9])
    (True, True)
    """
    beta = as_positive_scalar(beta, "beta")
    tip = as_positive_vector(tip, "tip")
    omega = _frequencies(omega, tip.size)
    n = tip.size
    lam = omega**2
    m_tip = 1 / float(np.sum(tip**2))
    # Lanczos on diag(lam) from the unit vector of the modes' last entries
    basis = np.zeros((n, n))
    basis[:, 0] = tip * np.sqrt(m_tip)
    diag, off = np.zeros(n), np.zeros(max(n - 1, 0))
    for k in range(n):
        z = lam * basis[:, k]
        diag[k] = basis[:, k] @ z
        for _ in range(2):                      # full reorthogonalisation, twice
            z -= basis[:, : k + 1] @ (basis[:, : k + 1].T @ z)
        if k + 1 < n:
            off[k] = np.linalg.norm(z)
            if not off[k] > 1e-13 * lam.max():
                raise ValueError("`omega`/`tip` give a degenerate chain (a tip entry too small)")
            basis[:, k + 1] = z / off[k]
    # physical order: the recursion's first vector is the tip coordinate
    J = np.diag(diag[::-1]) - np.diag(off[::-1], 1) - np.diag(off[::-1], -1)
    e1 = np.zeros(n)
    e1[0] = 1.0
    root_mass = np.linalg.solve(J, e1)
    if not np.all(root_mass > 0):
        raise ValueError("`omega`/`tip` give no fixed-free chain (ill-conditioned spectral data)")
    root_mass *= np.sqrt(m_tip) / root_mass[-1]
    K = root_mass[:, None] * J * root_mass[None, :]
    k = np.empty(n)
    k[1:] = -np.diag(K, 1)
    k[0] = K[0, 0] - (k[1] if n > 1 else 0.0)
    return Chain(masses=root_mass**2, stiffnesses=k, beta=beta)


def chain_for_q(q, *, beta: float, omega=None) -> Chain:
    """A chain with the sign-forcing ratios ``q`` (``q_j = q_{1,j+1}``), in closed form.

    The tip entries are chosen so that ``(Phi_nj omega_1/(Phi_n1 omega_j))**2 = q_{1j}``
    and the chain is built by :func:`chain_from_spectrum`, then scaled to ``m_1 = 1``.
    The chain reports ``q`` as given (like a designed chain), so its stability letters
    are decided exactly as from the ``q`` values.  Its averaged flow, in the scaled
    amplitudes ``A_i/A_i*``, equals that of :func:`saf_core.design_for_q` for the same
    ``q`` (tested); no bound on its mass ratios or frequency margins is imposed.

    Parameters
    ----------
    q : sequence of float
        ``n - 1`` positive ratios.
    beta : float
        Damping coefficient.
    omega : sequence of float, optional
        ``n`` ascending frequencies; default :func:`default_frequencies`.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.chain_for_q([1.14, 1.19], beta=0.02)
    >>> ch.q.tolist(), saf.stability_code(ch, saf.SignForcing(0.02), check_resonances=False)
    ([1.14, 1.19], 'SSS')
    """
    q = as_positive_vector(q, "q")
    n = q.size + 1
    omega = _frequencies(omega, n)
    tip = omega * np.sqrt(np.concatenate([[1.0], q]))
    chain = chain_from_spectrum(omega, tip, beta=beta)
    m1 = chain.masses[0]
    chain = Chain(masses=chain.masses / m1, stiffnesses=chain.stiffnesses / m1, beta=chain.beta)
    return chain._designed_for("q", q.tolist())


def chain_for_q_tilde(q_tilde, *, eps: float, beta: float, omega=None) -> Chain:
    """A chain with the Heaviside ratios ``q~_i = Phi_ni**2 eps/(beta omega_i**2)`` (Table 3),
    all ``n`` of them given, in closed form (:func:`chain_from_spectrum`).

    The chain reports ``q_tilde(eps)`` as given.  Its averaged flow in the scaled
    amplitudes ``Phi_ni A_i/x0`` equals that of :func:`saf_core.design_for_q_tilde` for the
    same ratios (tested).  Where :func:`~saf_core.design_for_q_tilde` leaves entries free
    (below 1), give them a value below 1 here: a mode with ``q~ < 1`` has no cycle, and
    at rest it is stable whatever the other modes do (``P_i <= 1/2`` in eq. 12).

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.chain_for_q_tilde([0.5, 1.66, 0.5, 1.23], eps=0.05, beta=0.02)
    >>> np.round(ch.q_tilde(0.05), 2).tolist()
    [0.5, 1.66, 0.5, 1.23]
    """
    q_tilde = as_positive_vector(q_tilde, "q_tilde")
    eps = as_positive_scalar(eps, "eps")
    beta = as_positive_scalar(beta, "beta")
    omega = _frequencies(omega, q_tilde.size)
    tip = np.sqrt(q_tilde * beta / eps) * omega
    chain = chain_from_spectrum(omega, tip, beta=beta)
    return chain._designed_for("q_tilde", q_tilde.tolist(), eps=eps)
