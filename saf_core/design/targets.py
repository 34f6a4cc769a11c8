"""Inverse design: a physical chain for prescribed ``q`` or ``q~`` values.

The stability results of the paper are stated in the modal ratios ``q_j`` (defined
after eq. 5, generalised to ``q_ij`` in eqs. 6-7 and Table 1) for sign forcing and
``q~_i`` (Table 3) for Heaviside forcing, not in masses and stiffnesses.  To simulate
a point of Figs. 2, 6, 8 or 9 one needs a chain that realises it.  Such a chain is
far from unique: ``q`` does not change when all masses or all stiffnesses are
scaled, and ``n - 1`` targets leave ``n - 1`` further directions free.  This module
picks, among the chains that hit the targets, the *least skewed* admissible one.

Admissible means

* every ratio ``m_i/m_1`` and ``k_i/k_1`` lies in ``[1/ratio_bound, ratio_bound]``;
* the frequency ratios keep the margin ``resonance_tol`` from the integers of
  ``harmonics`` (odd: the square-wave sign forcing has odd harmonics; all: the offset
  ``x0`` gives the Heaviside force even ones).  By default the widest margin of
  ``PREFERRED_RESONANCE_MARGINS`` that admits a chain is used (20 % from every
  integer down to 2 %, then 2 % from odd integers);
* with ``screen="prefer"`` (the default) or ``"require"``, also no mode pair inside
  its locking width (the *screen*,
  :func:`saf_core.resonance.screen.locking_screen`): near a ratio ``r omega_j ~ p omega_i``
  (1:1, 2:1, 3:1, 3:2) two modes can phase-lock, and the stability letters of the
  paper's independent-phase averaging (eqs. 6-8, Table 1; Tables 3-4) then no longer
  hold.  The screen solves the resonant slow flow of every pair near such a ratio at
  the candidate's own detuning, under the design's forcing, and admits the candidate
  when it gives the paper's letters for every pair and no three modes lock as a group.
  Sign forcing is screened at ``eps = SCREEN_SIGN_EPS``: the resonant flow scales with
  ``eps`` (amplitudes proportional to it, rates unchanged), so the verdict holds for
  every ``eps``.  Heaviside forcing is screened at the design's ``eps`` and a positive
  offset ``x0`` (only its sign matters: ``x0`` and the amplitudes scale together), or at
  the ``x0`` given.  With the screen on, the margin becomes a *preference* layered over
  it: after the preferred margins, a last tier with no margin at all
  (``SCREENED_LAST_MARGIN``) leaves the decision to the screen.  When even that finds
  no clear chain, ``"prefer"`` returns the chain of ``"off"`` and warns
  (``AveragingValidityWarning``); ``"require"`` raises :class:`DesignError`;
* every mode lightly damped, ``beta*omega_i/2 <= LIGHT_DAMPING_LIMIT`` (the
  assumption behind the averaging of eq. 2), so :class:`~saf_core.model.chain.Chain`
  issues no warning.  Scaling all masses lowers every frequency and changes neither
  ``q`` nor ``q~``, so by default ``m_1 = 1`` is raised when this needs it; with an
  explicit ``mass_scale`` (or ``omega1``) it becomes a constraint on the design;
* for :func:`design_for_q_tilde`, every entry left free stays at most ``free_max``.

*Least skewed* means the smallest Euclidean norm of the log ratios
``log(m_i/m_1)``, ``log(k_i/k_1)`` (``i >= 2``) -- the uniform chain scores 0.
The optimum often lies on a constraint, typically a frequency ratio exactly
``resonance_tol`` away from a resonant integer.  With the screen on, a candidate
that keeps the margin is the one ``"off"`` returns; the screen only rejects it when a
pair lies inside its locking width, so every ``"off"`` design that passes is kept
bitwise.

``screen="off"`` skips the screen (the margin is then the only
resonance rule, down to 2 % from odd integers); the book keeps it where a chapter
studies what that designer returned (chapter 7's longer chains, on which the
independent-phase criterion is put to the test) and chapter 4's Table 2 check, which
looks at the averaged flow only.  Where only that flow is drawn (it depends on the chain
only through ``q`` or ``q~``), :func:`saf_core.chain_for_q` builds a chain without any
search (the slider frames).

Method: targets and constraints are expressed in log parameters, where ``q`` and
``q~`` depend smoothly on the parameters through the eigenvalues and the tip
entries of the modes (analytic eigen-derivatives).  A deterministic multi-start
bounded least-squares search finds points of the solution manifold; each is then
polished by SLSQP, minimising the skew along the manifold while keeping every
frequency ratio inside the resonance-free band it started in; a final minimum-norm
Newton step brings the targets to machine precision.  The least skewed candidate
that passes an explicit check on the finished :class:`Chain` is returned.  The
screen costs one locked-state search per examined pair (about half a design), so it
runs last, on the least skewed candidates first, and stops at the first clear one.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.linalg

from .._util.validation import (as_choice, as_finite_scalar, as_int, as_positive_scalar,
                                as_positive_vector, as_scalar_in, as_seed)
from ..model.modal import stiffness_matrix
from ..model.chain import LIGHT_DAMPING_LIMIT, AveragingValidityWarning, Chain
from ..model.forcing import HeavisideForcing, SignForcing
from .cache import memoized
from .search import (DEFAULT_SCREEN, LOCKED_REASON, SCREEN_MODES, DesignError, Problem,
                     failure_summary, marked, screened, solve)

#: Default bound on every mass ratio ``m_i/m_1`` and stiffness ratio ``k_i/k_1``.
DEFAULT_RATIO_BOUND = 1e3
#: Default relative distance a frequency ratio must keep from every odd integer.
DEFAULT_RESONANCE_TOL = 0.02
#: ``(margin, harmonics)`` tried in turn when ``resonance_tol`` is left at ``None``: the
#: first that admits a chain wins.  Wide margins come first because a chain far from
#: every integer ratio needs no help from the screen; the last entry (2 % from odd
#: integers) was the hard minimum before the locking-width screen replaced it as the
#: admissibility rule.  With the screen on, ``SCREENED_LAST_MARGIN`` follows.
PREFERRED_RESONANCE_MARGINS = ((0.2, "all"), (0.15, "all"), (0.1, "all"), (0.05, "all"),
                               (DEFAULT_RESONANCE_TOL, "all"), (DEFAULT_RESONANCE_TOL, "odd"))
#: Margin of the tier that follows ``PREFERRED_RESONANCE_MARGINS`` when the locking-width
#: screen is on: none, so that the screen alone decides.
SCREENED_LAST_MARGIN = 0.0
#: ``eps`` of the sign forcing under which :func:`design_for_q` screens a candidate.  The
#: verdict is the same for every ``eps`` (the resonant flow scales with it, see
#: :func:`saf_core.resonance.screen.locking_screen`), so the design needs none.
SCREEN_SIGN_EPS = 1.0
#: Offset ``x0`` of the Heaviside screen when :func:`design_for_q_tilde` is given none:
#: positive, the paper's case (Appendix C); only its sign changes the verdict.
SCREEN_X0 = 1.0
#: Default cap on the ``q~`` entries left free in :func:`design_for_q_tilde`; a clear
#: margin below 1, where the trivial solution of that mode turns unstable (Table 3).
DEFAULT_FREE_MAX = 0.9
#: Relative accuracy to which the returned chain reproduces the targets.
TARGET_RTOL = 1e-10

# ----------------------------------------------------------------------------
# argument checks
# ----------------------------------------------------------------------------
#: Largest ``beta`` a design accepts: the light-damping mass scale grows as ``beta**2``.
MAX_DESIGN_BETA = 1e100


def _check_harmonics(harmonics):
    as_choice(harmonics, "harmonics", ("odd", "all"))


def _check_beta(beta):
    beta = as_positive_scalar(beta, "beta")
    if beta > MAX_DESIGN_BETA:
        raise ValueError(f"`beta` must be at most {MAX_DESIGN_BETA:g} for a design (the masses "
                         f"that keep the modes lightly damped would overflow), got {beta!r}")


def _check_options(ratio_bound, resonance_tol, n_starts, seed):
    ratio_bound = as_positive_scalar(ratio_bound, "ratio_bound")
    if ratio_bound <= 1:
        raise ValueError(f"`ratio_bound` must exceed 1, got {ratio_bound!r}")
    tol = as_scalar_in(resonance_tol, "resonance_tol", 0.0, 0.5, closed="left")
    n_starts = as_int(n_starts, "n_starts", minimum=1, maximum=1000)
    seed = as_seed(seed)
    return math.log(ratio_bound), tol, n_starts, seed


def _as_targets_with_free(value, name: str) -> np.ndarray:
    """1-D float array of targets where NaN (or None) marks a free entry; the prescribed
    entries must be positive and finite, and at least one must be prescribed."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 1:
        return as_positive_vector(value, name)        # raises, in the shared wording
    free = np.isnan(arr)
    if arr.size and free.all():
        raise ValueError(f"`{name}` must prescribe at least one value, got {_format(arr)}")
    as_positive_vector(arr[~free], name)
    return arr


def _format(arr: np.ndarray) -> str:
    return "[" + ", ".join("None" if np.isnan(x) else f"{x:g}" for x in arr) + "]"


# ----------------------------------------------------------------------------
# public API
# ----------------------------------------------------------------------------
#: Largest modal damping ratio the automatic mass scaling aims at: just inside the
#: light-damping limit of :class:`Chain`, so that no warning is issued.
AUTO_DAMPING_RATIO = 0.999 * LIGHT_DAMPING_LIMIT


def _light_damping_mass_scale(masses: np.ndarray, stiffnesses: np.ndarray, beta: float) -> float:
    """Smallest factor >= 1 on all masses that leaves every ``beta*omega_i/2`` in range.

    Scaling all masses by ``s`` divides every frequency by ``sqrt(s)`` and leaves both
    ``q`` and ``q~`` unchanged, so this costs nothing in the targets.
    """
    w2_max = scipy.linalg.eigh(stiffness_matrix(stiffnesses), np.diag(masses),
                               eigvals_only=True)[-1]
    return max(1.0, beta**2 * w2_max / (4 * AUTO_DAMPING_RATIO**2))


def _no_admissible_chain(argument, targets, n, ratio_bound, tol, harmonics, screened, extra,
                         candidates):
    integers = "odd integers" if harmonics == "odd" else "integers"
    locking = (f", no mode pair inside its locking width under {screened}"
               if screened is not None else "")
    return DesignError(
        f"`{argument}` = {_format(targets)} is not reachable: no {n}-mass chain was found with "
        f"every m_i/m_1 and k_i/k_1 in [{1 / ratio_bound:g}, {ratio_bound:g}], frequency "
        f"ratios at least {tol:g} (relative) from {integers}{locking} and damping ratios "
        f"beta*omega_i/2 <= {LIGHT_DAMPING_LIMIT}{extra}; attempts: {failure_summary(candidates)}"
    )


def _widest_margin(design, targets, options, allowed=("all", "odd")):
    """Run ``design`` with the first preferred ``(resonance_tol, harmonics)`` that works.

    With the locking-width screen on (``options["screen"]``), the margins are tried with
    the screen required, and a last tier without any margin
    (:data:`SCREENED_LAST_MARGIN`) follows them: the screen alone then decides whether a
    chain near an integer ratio is admissible.  With ``"prefer"``, a target no clear chain
    reaches gets the chain of the designer without the screen, with a warning.
    """
    preferred = [tier for tier in PREFERRED_RESONANCE_MARGINS if tier[1] in allowed]
    passes = [(preferred, options["screen"])]
    if options["screen"] != "off":
        # every margin with the screen required first; only then, with "prefer", the
        # margins again, accepting at the first that admits any chain the best it has
        passes = [(preferred + [(SCREENED_LAST_MARGIN, allowed[-1])], "require")]
        if options["screen"] == "prefer":
            passes.append((preferred, "prefer"))
    errors = []
    for tiers, screen in passes:
        for margin, harmonics in tiers:
            try:
                return design(targets, resonance_tol=margin, harmonics=harmonics,
                              **{**options, "screen": screen})
            except DesignError as exc:
                last = exc
        errors.append(last)
    raise errors[0]   # the last margin of the first pass: its reasons include the screen's


def _solve_screened(problem: Problem, build, check_outputs, mode, locking, **kwargs):
    """:func:`solve` under the screen ``mode`` (see :func:`design_for_q`)."""
    if mode == "off":
        return solve(problem, build, check_outputs, **kwargs)
    chain, candidates = solve(problem, build, check_outputs, screen=locking, **kwargs)
    if chain is None and mode == "prefer" and any(
            (c.reason or "").startswith(LOCKED_REASON) for c in candidates):
        chain, _ = solve(problem, build, check_outputs, **kwargs)
        warnings.warn(
            "no candidate chain is clear of locking: returning the least skewed one, with "
            f"mode pairs inside their locking width ({locking(chain).summary()}); the paper's "
            "independent-phase stability letters may not hold for it (see "
            "saf_core.resonance.screen.locking_screen; `screen`='require' refuses such a chain)",
            AveragingValidityWarning, stacklevel=2)
    return chain, candidates


@memoized
def design_for_q(q, *, beta, mass_scale=None, stiffness_scale=1.0, omega1=None,
                 ratio_bound=DEFAULT_RATIO_BOUND, resonance_tol=None, harmonics="odd",
                 screen=DEFAULT_SCREEN, n_starts=12, seed=0) -> Chain:
    """Least skewed admissible chain whose sign-forcing ratios ``q`` equal the targets.

    ``q_j = (Phi_{n,j+1} omega_1 / (Phi_{n1} omega_{j+1}))**2`` (the ``q`` after eq. 5,
    ``q_1, q_2`` of Table 1; :attr:`Chain.q`) decide which single-mode limit cycles
    are stable (eqs. 6-8, Table 1).  They are unchanged when all masses or all
    stiffnesses are scaled, so the shape of the chain is designed with
    ``m_1 = k_1 = 1`` and then scaled.

    Parameters
    ----------
    q : sequence of float
        Targets ``q_1 .. q_{n-1}``, positive; the chain gets ``n = len(q) + 1`` masses.
    beta : float
        Damping coefficient of the returned chain (``C = beta*K``); it does not affect
        ``q`` but every mode must stay lightly damped, ``beta*omega_i/2 <= 0.1``.
    mass_scale : float, optional
        ``m_1`` of the returned chain (all masses scale with it).  By default
        ``m_1 = 1``, or larger if needed to keep every mode lightly damped.
    stiffness_scale : float, optional
        ``k_1`` of the returned chain (all stiffnesses scale with it).
    omega1 : float, optional
        Fundamental frequency of the returned chain; when given, the stiffnesses are
        scaled to reach it and ``stiffness_scale`` must be left at its default.
    ratio_bound : float, optional
        Every ``m_i/m_1`` and ``k_i/k_1`` must lie in ``[1/ratio_bound, ratio_bound]``.
    resonance_tol : float, optional
        No ``omega_j/omega_i`` may lie within this relative distance of an integer of
        ``harmonics`` (1 included, i.e. nearly repeated frequencies); 0 asks for no
        margin, leaving near-integer ratios to the screen.  By default the first entry
        of ``PREFERRED_RESONANCE_MARGINS`` that admits a chain (20 % down to 2 % from
        every integer, then 2 % from odd integers) and, with ``screen``, finally no
        margin.
    harmonics : {"odd", "all"}
        With an explicit ``resonance_tol``: keep the margin from odd integer ratios
        only or from every integer ratio.
    screen : {"prefer", "require", "off"}, optional
        The locking-width screen under sign forcing
        (:func:`saf_core.resonance.screen.locking_screen`, at any ``eps``: the verdict does not
        depend on it).  ``"prefer"`` (default): admit only chains with no mode pair
        inside its locking width, but when no clear chain is found at any margin,
        return the chain ``"off"`` would and warn (``AveragingValidityWarning``, naming
        the locked pairs), so that every target stays reachable.  ``"require"``: the
        same without the fallback (:class:`DesignError`).  ``"off"``: the margin is the
        only resonance rule and stops at 2 % from odd integers.
    n_starts : int, optional
        Number of deterministic starts of the search (the first is the uniform chain).
    seed : int, optional
        Seed of the start points; the result is a deterministic function of the inputs.

    Returns
    -------
    Chain
        ``chain.q`` equals ``q`` to ``1e-10`` relative; among the admissible chains
        found it has the smallest norm of the log ratios ``log(m_i/m_1)``,
        ``log(k_i/k_1)``.

    Raises
    ------
    DesignError
        (a ``ValueError``) if no admissible chain realising ``q`` was found; the
        message lists why each candidate was refused (for the screen: the pairs inside
        their locking width, with their ratio, detuning and letters).
    ValueError
        For non-positive, non-finite or wrongly shaped ``q`` and bad options.

    See Also
    --------
    design_for_q_tilde : the Heaviside-forcing counterpart.

    Examples
    --------
    The 2-DOF chain of Fig. 2(b), where both single-mode limit cycles are stable:

    >>> import saf_core as saf
    >>> ch = saf.design_for_q([0.75], beta=0.02)
    >>> ch.n, bool(abs(ch.q[0] / 0.75 - 1) < 1e-10)
    (2, True)
    >>> ch.frequency_ratio_resonances(0.02)
    []

    The screen at work: without it (``screen="off"``) the least skewed chain for
    ``q = (0.694, 1.328, 1.708)`` keeps 5 % from every integer and puts
    ``omega_4/omega_3`` at 1.05, where modes 3 and 4 lock (mode 3's cycle loses the
    stability that eq. 7 gives it).  By default that chain is refused and the design
    moves to the next margin:

    >>> from saf_core.resonance.screen import locking_screen
    >>> old = saf.design_for_q([0.694, 1.328, 1.708], beta=0.02, screen="off")
    >>> round(float(old.omega[3] / old.omega[2]), 3), locking_screen(old, saf.SignForcing(1.0)).summary()
    (1.05, 'modes 3-4 at 1:1 (2.73 decay rates, letters SS -> US)')
    >>> new = saf.design_for_q([0.694, 1.328, 1.708], beta=0.02)
    >>> round(float(new.omega[3] / new.omega[2]), 3), locking_screen(new, saf.SignForcing(1.0)).clear
    (1.2, True)

    A 3-DOF point of Fig. 6 with the fundamental frequency set to 1:

    >>> ch = saf.design_for_q([1.067, 0.422], beta=0.02, omega1=1.0)
    >>> ch.q.round(10).tolist(), round(float(ch.omega[0]), 12)
    ([1.067, 0.422], 1.0)
    """
    _check_harmonics(harmonics)
    _check_beta(beta)
    screen = as_choice(screen, "screen", SCREEN_MODES)
    if resonance_tol is None:
        return _widest_margin(design_for_q, q, dict(
            beta=beta, mass_scale=mass_scale, stiffness_scale=stiffness_scale, omega1=omega1,
            ratio_bound=ratio_bound, screen=screen, n_starts=n_starts, seed=seed))
    if harmonics not in ("odd", "all"):
        raise ValueError(f"`harmonics` must be 'odd' or 'all', got {harmonics!r}")
    targets = as_positive_vector(q, "q")
    beta = as_positive_scalar(beta, "beta")
    if mass_scale is not None:
        mass_scale = as_positive_scalar(mass_scale, "mass_scale")
    stiffness_scale = as_positive_scalar(stiffness_scale, "stiffness_scale")
    if omega1 is not None:
        omega1 = as_positive_scalar(omega1, "omega1")
        if stiffness_scale != 1.0:
            raise ValueError("`omega1` and `stiffness_scale` cannot both be set: "
                             "the stiffness scale fixes the fundamental frequency")
    log_bound, tol, n_starts, seed = _check_options(ratio_bound, resonance_tol, n_starts, seed)

    n = targets.size + 1
    # u = [log m_2..m_n, log k_2..k_n]; m_1 = k_1 = 1 while designing.
    transform = np.zeros((2 * n, 2 * n - 2))
    transform[1:n, : n - 1] = np.eye(n - 1)
    transform[n + 1:, n - 1:] = np.eye(n - 1)
    # log q_j = log lam_1 - log lam_{j+1} + 2 log tip_{j+1} - 2 log tip_1
    out = np.zeros((n - 1, 2 * n))
    out[:, 0] = 1.0
    out[:, 1:n] -= np.eye(n - 1)
    out[:, n] = -2.0
    out[:, n + 1:] += 2 * np.eye(n - 1)
    # log omega_n of the final chain, which light damping bounds -- unless the masses
    # are scaled afterwards, which can always lower the frequencies enough.
    damping_row = np.zeros(n)
    damping_row[-1] = 0.5
    log_omega_max = math.log(2 * LIGHT_DAMPING_LIMIT / beta)
    if omega1 is not None:
        damping_row[0] = -0.5
        damping_offset = math.log(omega1)
    elif mass_scale is not None:
        damping_offset = 0.5 * math.log(stiffness_scale / mass_scale)
    else:
        damping_offset, log_omega_max = 0.0, math.inf
    problem = Problem(
        n=n, transform=transform, out_matrix=out, out_offset=np.zeros(n - 1),
        eq_idx=np.arange(n - 1), log_target=np.log(targets),
        cap_idx=np.zeros(0, int), log_cap=0.0,
        ratio_idx=np.arange(2 * n - 2), log_ratio_bound=log_bound, resonance_tol=tol,
        damping_row=damping_row, damping_offset=damping_offset, log_omega_max=log_omega_max,
        harmonics=harmonics,
    )

    def build(u):
        log_p = transform @ u
        masses = np.exp(log_p[:n])
        stiffnesses = np.exp(log_p[n:])
        if omega1 is not None:
            masses *= 1.0 if mass_scale is None else mass_scale
            w2_first = scipy.linalg.eigh(stiffness_matrix(stiffnesses), np.diag(masses),
                                         eigvals_only=True)[0]
            stiffnesses *= omega1**2 / w2_first
        else:
            stiffnesses *= stiffness_scale
            masses *= (_light_damping_mass_scale(masses, stiffnesses, beta)
                       if mass_scale is None else mass_scale)
        return Chain(masses=masses, stiffnesses=stiffnesses, beta=beta)

    def check(chain):
        if np.max(np.abs(chain.q / targets - 1)) > TARGET_RTOL:
            return "targets not met to 1e-10"
        return None

    forcing = SignForcing(SCREEN_SIGN_EPS)

    def locking(chain):
        return screened(marked(chain, "q", targets), forcing)

    chain, candidates = _solve_screened(problem, build, check, screen, locking,
                                        n_starts=n_starts, seed=seed)
    if chain is None:
        extra = f" at beta={beta:g}"
        if math.isfinite(log_omega_max):
            extra += (" (a smaller `omega1` or `stiffness_scale`, or a larger `mass_scale`, "
                      "lowers the frequencies)")
        raise _no_admissible_chain("q", targets, n, ratio_bound, tol, harmonics,
                                   "sign forcing" if screen != "off" else None, extra,
                                   candidates)
    return chain


@memoized
def design_for_q_tilde(q_tilde, *, eps, beta, mass_scale=None, free_max=DEFAULT_FREE_MAX,
                       ratio_bound=DEFAULT_RATIO_BOUND, resonance_tol=None, harmonics="all",
                       screen=DEFAULT_SCREEN, x0=None, n_starts=12, seed=0) -> Chain:
    """Least skewed admissible chain whose Heaviside ratios ``q~`` equal the targets.

    ``q~_i = Phi_ni**2 * eps / (beta*omega_i**2)`` (Table 3; :meth:`Chain.q_tilde`)
    compares the energy fed into mode ``i`` with its damping: the trivial solution of
    mode ``i`` is unstable for ``q~_i > 1`` and a single-mode limit cycle exists for
    ``1 < q~_i < 2`` (eq. 18, Tables 3-4).  ``q~`` is unchanged when all masses are
    scaled but falls as ``1/k`` when all stiffnesses are, so only ``m_1`` is fixed.

    Parameters
    ----------
    q_tilde : sequence of float or None
        Targets ``q~_1 .. q~_n``; the chain gets ``n = len(q_tilde)`` masses.  An entry
        ``None`` (or NaN) is left free, subject only to ``q~_i <= free_max`` -- the way
        to ask for "``q~_1, q~_3 < 1``" as in Fig. 8.
    eps : float
        Heaviside forcing strength of :class:`~saf_core.model.forcing.HeavisideForcing`.
    beta : float
        Damping coefficient of the returned chain (``C = beta*K``).
    mass_scale : float, optional
        ``m_1`` of the returned chain.  It leaves ``q~`` unchanged but divides every
        frequency by ``sqrt(mass_scale)``.  By default ``m_1 = 1``, or larger if needed
        to keep every mode lightly damped (``beta*omega_i/2 <= 0.1``); a given value is
        kept, and light damping then becomes a constraint on the design.
    free_max : float, optional
        Upper bound of the free entries, default 0.9 (a margin below 1).
    ratio_bound, resonance_tol, harmonics, n_starts, seed
        As in :func:`design_for_q`; the preferred margins are those from every integer.
    screen : {"prefer", "require", "off"}, optional
        As in :func:`design_for_q` (default ``"prefer"``; ``"off"`` is the designer
        before the screen), with the screen under ``HeavisideForcing(eps, x0)``.
    x0 : float, optional
        Offset of the Heaviside forcing the chain is screened for.  The resonant flow
        is unchanged when ``x0`` and every amplitude are scaled together, so only its
        sign matters; by default a positive offset (``SCREEN_X0``), the case of the
        paper and of the book (``x0 = 0.03``).

    Returns
    -------
    Chain
        ``chain.q_tilde(eps)`` equals every prescribed entry to ``1e-10`` relative
        and is at most ``free_max`` at the free ones.

    Raises
    ------
    DesignError
        (a ``ValueError``) if no admissible chain realising ``q_tilde`` was found.
    ValueError
        For non-positive, non-finite or wrongly shaped ``q_tilde`` and bad options.

    See Also
    --------
    design_for_q : the sign-forcing counterpart.

    Examples
    --------
    The 4-DOF chain of Fig. 8(b): limit cycles possible only in modes 2 and 4.

    >>> import saf_core as saf
    >>> ch = saf.design_for_q_tilde([None, 1.55, None, 1.55], eps=0.05, beta=0.02)
    >>> qt = ch.q_tilde(0.05)
    >>> qt[[1, 3]].round(10).tolist(), bool(qt[0] <= 0.9 and qt[2] <= 0.9)
    ([1.55, 1.55], True)
    """
    _check_harmonics(harmonics)
    _check_beta(beta)
    screen = as_choice(screen, "screen", SCREEN_MODES)
    if x0 is not None:
        x0 = as_finite_scalar(x0, "x0")
    if resonance_tol is None:
        return _widest_margin(design_for_q_tilde, q_tilde, dict(
            eps=eps, beta=beta, mass_scale=mass_scale, free_max=free_max,
            ratio_bound=ratio_bound, screen=screen, x0=x0, n_starts=n_starts, seed=seed),
            allowed=("all",))
    if harmonics not in ("odd", "all"):
        raise ValueError(f"`harmonics` must be 'odd' or 'all', got {harmonics!r}")
    targets = _as_targets_with_free(q_tilde, "q_tilde")
    eps = as_positive_scalar(eps, "eps")
    beta = as_positive_scalar(beta, "beta")
    if mass_scale is not None:
        mass_scale = as_positive_scalar(mass_scale, "mass_scale")
    free_max = as_positive_scalar(free_max, "free_max")
    log_bound, tol, n_starts, seed = _check_options(ratio_bound, resonance_tol, n_starts, seed)

    n = targets.size
    given = ~np.isnan(targets)
    # u = [log m_2..m_n, log k_1, log(k_2/k_1)..log(k_n/k_1)]; m_1 = 1 while designing.
    dim = 2 * n - 1
    transform = np.zeros((2 * n, dim))
    transform[1:n, : n - 1] = np.eye(n - 1)
    transform[n:, n - 1] = 1.0
    transform[n + 1:, n:] = np.eye(n - 1)
    # log q~_i = 2 log tip_i - log lam_i + log(eps/beta)
    out = np.hstack([-np.eye(n), 2 * np.eye(n)])
    damping_row = np.zeros(n)
    damping_row[-1] = 0.5
    problem = Problem(
        n=n, transform=transform, out_matrix=out, out_offset=np.full(n, math.log(eps / beta)),
        eq_idx=np.flatnonzero(given), log_target=np.log(targets[given]),
        cap_idx=np.flatnonzero(~given), log_cap=math.log(free_max),
        ratio_idx=np.delete(np.arange(dim), n - 1), log_ratio_bound=log_bound,
        resonance_tol=tol, damping_row=damping_row,
        damping_offset=0.0 if mass_scale is None else -0.5 * math.log(mass_scale),
        log_omega_max=math.inf if mass_scale is None
        else math.log(2 * LIGHT_DAMPING_LIMIT / beta),
        harmonics=harmonics,
    )

    def prepare(u):
        # q~ falls as 1/k: shift the overall stiffness so the prescribed entries are
        # matched on average, a cheap start for the search.
        u = u.copy()
        r, _ = problem.target_residual(u)
        u[n - 1] += float(np.mean(r))
        return u

    def build(u):
        log_p = transform @ u
        masses = np.exp(log_p[:n])
        stiffnesses = np.exp(log_p[n:])
        masses *= (_light_damping_mass_scale(masses, stiffnesses, beta)
                   if mass_scale is None else mass_scale)
        return Chain(masses=masses, stiffnesses=stiffnesses, beta=beta)

    def check(chain):
        achieved = chain.q_tilde(eps)
        if np.max(np.abs(achieved[given] / targets[given] - 1)) > TARGET_RTOL:
            return "targets not met to 1e-10"
        if np.any(achieved[~given] > free_max):
            return "a free entry above free_max"
        return None

    forcing = HeavisideForcing(eps, SCREEN_X0 if x0 is None else x0)

    def locking(chain):
        return screened(marked(chain, "q_tilde", targets, eps), forcing)

    chain, candidates = _solve_screened(problem, build, check, screen, locking,
                                        n_starts=n_starts, seed=seed, prepare=prepare)
    if chain is None:
        extra = f", free entries <= {free_max:g}, at eps={eps:g}, beta={beta:g}"
        if mass_scale is not None:
            extra += " (a larger `mass_scale` lowers the frequencies)"
        raise _no_admissible_chain("q_tilde", targets, n, ratio_bound, tol, harmonics,
                                   f"Heaviside forcing (x0 {'> 0' if x0 is None else f'= {x0:g}'})"
                                   if screen != "off" else None, extra, candidates)
    return chain
