"""Figures of the book.

The figure functions draw data computed elsewhere in ``saf_core`` (or call its
public functions); no algorithm lives here.  The static sliders are book plumbing and
live in :mod:`saf_core.book.widgets`.
"""
from __future__ import annotations

import numpy as np

from ._util.validation import as_int, as_positive_scalar
from .averaging.axial import axial_amplitudes
from .averaging.critical import axial_points, mixed_points


#: One colour per mode across the whole book: mode ``k`` (1-based) is drawn in
#: ``MODE_COLORS[k - 1]`` in every figure (basin bars, envelopes, maps, curves).  These
#: are matplotlib's default cycle ("C0", "C1", ...), written out so that a change of
#: style cannot change them.
MODE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
               "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
#: Colour of "no single-mode limit cycle" (basin label 0, category "none").
NO_MODE_COLOR = "#999999"
#: Colour of steady mixed-mode motion (the basin label MIXED) in basin bar charts.
MIXED_COLOR = "#9e9ac8"
#: Colour of a stability code with every mode stable (e.g. "SSS"), a mixture of all.
ALL_STABLE_COLOR = "#d6cce3"


def mode_color(k: int) -> str:
    """The colour of mode ``k`` (1-based) in every figure of the book.

    Examples
    --------
    >>> from saf_core.plotting import mode_color
    >>> mode_color(1), mode_color(2)
    ('#1f77b4', '#ff7f0e')
    """
    k = as_int(k, "k", minimum=1)
    return MODE_COLORS[(k - 1) % len(MODE_COLORS)]


def _mix(colors, lightness: float) -> str:
    """Average of ``colors`` blended towards white by ``lightness`` (0: none, 1: white)."""
    from matplotlib.colors import to_hex, to_rgb

    rgb = np.mean([to_rgb(c) for c in colors], axis=0)
    return to_hex(rgb + (1 - rgb) * lightness)


def mode_tint(k: int, lightness: float = 0.55) -> str:
    """``mode_color(k)`` blended towards white: the background of a map region where
    mode ``k`` is the stable one."""
    return _mix([mode_color(k)], lightness)


def stability_code_colors(codes) -> dict:
    """``{code: colour}`` for stability codes ("SUU", "SS", ...): a code with one
    stable mode gets that mode's tint (:func:`mode_tint`), one with several stable
    modes the mean of their colours, lightened, and one with every mode stable (of three
    or more) :data:`ALL_STABLE_COLOR`.

    Examples
    --------
    >>> from saf_core.plotting import stability_code_colors, mode_tint
    >>> colors = stability_code_colors(["SUU", "USU", "SSS"])
    >>> colors["SUU"] == mode_tint(1), colors["USU"] == mode_tint(2)
    (True, True)
    """
    out = {}
    for code in codes:
        stable = [k + 1 for k, c in enumerate(code) if c == "S"]
        if not stable:
            out[code] = NO_MODE_COLOR
        elif len(stable) == 1:
            out[code] = mode_tint(stable[0])
        elif len(stable) == len(code) and len(code) > 2:
            out[code] = ALL_STABLE_COLOR
        else:
            out[code] = _mix([mode_color(k) for k in stable], 0.4)
    return out


def mode_category_colors(modes=(2, 4)) -> dict:
    """Colours of the categories of a two-mode stability map (Fig. 8(d)):
    ``"mode i"`` and ``"mode j"`` in their modes' tints, ``"bistable"`` their mixture,
    ``"none"`` light grey."""
    i, j = modes
    return {f"mode {i}": mode_tint(i), f"mode {j}": mode_tint(j),
            "bistable": _mix([mode_color(i), mode_color(j)], 0.15), "none": "#d9d9d9"}


def _spring(ax, x0, x1, y, coils=5, height=0.12, **kw):
    xs = np.linspace(x0, x1, 4 * coils + 3)
    ys = np.full_like(xs, y)
    ys[2:-2:2] = y + height
    ys[3:-2:2] = y - height
    ax.plot(xs, ys, **kw)


def _damper(ax, x0, x1, y, **kw):
    mid = (x0 + x1) / 2
    w = 0.08
    ax.plot([x0, mid - 0.05], [y, y], **kw)
    ax.plot([mid - 0.05, mid - 0.05], [y - w, y + w], **kw)
    ax.plot([mid - 0.12, mid + 0.08, mid + 0.08, mid - 0.12],
            [y + 1.4 * w, y + 1.4 * w, y - 1.4 * w, y - 1.4 * w], **kw)
    ax.plot([mid + 0.08, x1], [y, y], **kw)


def plot_chain_schematic(n: int = 4, ax=None, forcing_label: str = r"$f(x_n, \dot x_n)$"):
    """Fig 1: fixed-free chain of ``n`` masses with springs, dampers and a tip force.

    Parameters
    ----------
    n : int
        Number of masses drawn (the last one is labelled ``m_n``).
    ax : matplotlib Axes, optional
        Where to draw; a new figure is made if omitted.
    forcing_label : str
        Label of the force arrow on the end mass.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from saf_core.plotting import plot_chain_schematic
    >>> fig = plot_chain_schematic(3)
    >>> len(fig.axes)
    1
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    n = as_int(n, "n", minimum=1, maximum=50)
    if ax is None:
        fig, ax = plt.subplots(figsize=(1.9 * n + 2.2, 2.0))
    else:
        fig = ax.figure
    line = dict(color="k", lw=1.2)
    gap, box = 1.3, 0.7
    ax.add_patch(Rectangle((-0.25, -0.6), 0.25, 1.2, hatch="///", fill=False, lw=0))
    ax.plot([0, 0], [-0.6, 0.6], **line)
    left = 0.0
    names = [f"$m_{{{j}}}$" for j in range(1, n + 1)]
    if n > 3:
        names[-2] = r"$m_{n-1}$"
        names[-1] = r"$m_{n}$"
    for j in range(n):
        x = left + gap
        _spring(ax, left, x, 0.22, **line)
        _damper(ax, left, x, -0.22, **line)
        label = f"$k_{{{j + 1}}}$" if (n <= 3 or j < n - 2) else ("$k_{n-1}$" if j == n - 2 else "$k_n$")
        ax.text((left + x) / 2, 0.45, label, ha="center", fontsize=10)
        ax.add_patch(Rectangle((x, -0.4), box, 0.8, fc="#dbe7f3", ec="k", lw=1.2))
        ax.text(x + box / 2, 0, names[j], ha="center", va="center", fontsize=11)
        ax.annotate("", xy=(x + box / 2 + 0.35, -0.62), xytext=(x + box / 2 - 0.05, -0.62),
                    arrowprops=dict(arrowstyle="->", lw=1))
        ax.text(x + box / 2 + 0.4, -0.7, f"$x_{{{j + 1}}}$" if names[j][3:4].isdigit() else
                names[j].replace("m", "x"), fontsize=10, va="center")
        left = x + box
    ax.annotate("", xy=(left + 1.0, 0), xytext=(left, 0),
                arrowprops=dict(arrowstyle="-|>", lw=1.6, color="C3"))
    ax.text(left + 1.05, 0.12, forcing_label, color="C3", fontsize=11)
    ax.text(gap / 2, -0.58, r"$c_j=\beta k_j$", ha="center", fontsize=10)
    ax.set_xlim(-0.4, left + 2.2)
    ax.set_ylim(-0.9, 0.8)
    ax.set_aspect("equal")
    ax.axis("off")
    return fig


# -- one-dimensional slow flows (SDOF, Figs 10-11) ---------------------------------
def plot_slow_flow_1d(ax, A, dA, *, fixed_points=(), stable=(), label=None, color=None):
    """Draw ``dA/dt`` against ``A`` with its fixed points (filled = stable, open = unstable).

    Parameters
    ----------
    ax : matplotlib Axes
    A, dA : array_like
        Amplitudes and the slow-flow rate at them (e.g. from ``SlowFlow.rhs``).
    fixed_points : sequence of float
        Amplitudes of the fixed points to mark.
    stable : sequence of bool
        Stability of each fixed point.
    label, color : optional
        Passed to ``ax.plot``.
    """
    line, = ax.plot(A, dA, label=label, color=color)
    for a, s in zip(fixed_points, stable):
        ax.plot([a], [0.0], "o", ms=7, color=line.get_color(),
                mfc=line.get_color() if s else "white", zorder=3)
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_xlabel("$A$")
    ax.set_ylabel(r"$\dot A$")
    return line


# -- simulations ---------------------------------------------------------------------
def plot_sdof_runs(axes, runs, *, period: float, window, switch_x=None):
    """Long runs of a one-mass oscillator in three panels (Fig 10): the envelope, the
    motion in a time window, and the phase plane in that window.

    Hundreds of periods drawn in full give solid bands; the envelope (largest
    :math:`|x|` in each period, on a log scale) shows the growth or decay, and the
    window shows the cycles themselves.

    Parameters
    ----------
    axes : three matplotlib Axes
        For the envelope, the time window and the phase plane.
    runs : sequence of simulation results
        Each with ``t`` (uniformly sampled, at least two samples per period) and ``x``,
        ``v`` of shape (1, len(t)), as ``saf_core.simulate`` returns for one mass.
        Run ``k`` is drawn in colour ``C{k}`` and labelled by its initial displacement.
    period : float
        Oscillation period over which each envelope point takes the largest :math:`|x|`.
    window : (float, float)
        First and last time shown in the second and third panels.
    switch_x : float, optional
        Displacement ``x = switch_x`` where the force switches, dashed in the phase plane.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from saf_core.plotting import plot_sdof_runs
    >>> t = np.linspace(0, 20 * np.pi, 2001)
    >>> run = SimpleNamespace(t=t, x=np.exp(-t / 50)[None] * np.cos(t), v=-np.sin(t)[None])
    >>> fig, axes = plt.subplots(1, 3)
    >>> plot_sdof_runs(axes, [run], period=2 * np.pi, window=(0, 4 * np.pi), switch_x=0.5)
    >>> len(axes[0].lines[0].get_xdata())  # one point per period
    10
    >>> plt.close(fig)
    """
    period = as_positive_scalar(period, "period")
    start, stop = (float(w) for w in window)
    if not start < stop:
        raise ValueError(f"`window` must be (start, stop) with start < stop, got {window!r}")
    ax_env, ax_window, ax_phase = axes
    for k, res in enumerate(runs):
        t, x, v = np.asarray(res.t), np.asarray(res.x)[0], np.asarray(res.v)[0]
        per = int(period / (t[1] - t[0]))  # samples per period
        if per < 2:
            raise ValueError(f"run {k} has fewer than two samples per period {period:g}")
        m = len(x) // per * per
        ax_env.semilogy(t[:m:per], np.abs(x[:m]).reshape(-1, per).max(axis=1),
                        color=f"C{k}", label=f"$x(0)={x[0]:g}$")
        shown = (t >= start) & (t <= stop)
        ax_window.plot(t[shown], x[shown], color=f"C{k}", lw=1)
        # the first runs drawn wider, so that a cycle two runs share stays visible
        ax_phase.plot(x[shown], v[shown], color=f"C{k}", lw=max(2 - k, 0.5))
    if switch_x is not None:
        ax_phase.axvline(switch_x, color="C3", ls="--", lw=1)
    ax_env.set(xlabel="$t$", ylabel=r"max $|x|$ per period")
    ax_window.set(xlabel="$t$", ylabel="$x$")
    ax_phase.set(xlabel="$x$", ylabel=r"$\dot x$")


def plot_basin_fractions(ax, fractions: dict, stderr: dict | None = None, *, n_modes: int,
                         title: str = ""):
    """Bar chart of the share of initial conditions ending on each attractor (Figs 6, 8, 9).

    Parameters
    ----------
    ax : matplotlib Axes
    fractions : dict
        ``{label: fraction}`` with label ``k`` = single-mode limit cycle of mode ``k``,
        ``-2`` = mixed-mode motion, ``0`` = anything else, ``-1`` = diverged (``saf_core``
        basin labels).
    stderr : dict, optional
        Standard errors with the same keys, drawn as error bars.
    n_modes : int
        Number of modes (bars for every mode are drawn, empty ones included).
    title : str
    """
    labels = list(range(1, n_modes + 1)) + [0]
    # short tick labels (the axis says "mode") so five or six bars fit a narrow panel
    names = [str(k) for k in range(1, n_modes + 1)] + ["other"]
    if fractions.get(-2, 0):      # steady mixed-mode motion (saf_core.simulation.mixed_modes)
        labels.append(-2)
        names.append("mixed")
    if fractions.get(-1, 0):
        labels.append(-1)
        names.append("div.")
    heights = [100 * float(fractions.get(k, 0.0)) for k in labels]
    errs = None if stderr is None else [100 * float(stderr.get(k, 0.0)) for k in labels]
    colors = [mode_color(k) if k > 0 else (MIXED_COLOR if k == -2 else NO_MODE_COLOR)
              for k in labels]
    ax.bar(names, heights, yerr=errs, color=colors, capsize=3)
    tops = heights if errs is None else [h + e for h, e in zip(heights, errs)]
    for x, (h, top) in enumerate(zip(heights, tops)):
        # above the error bar, so the label never sits under it
        ax.text(x, top + 2, f"{h:.0f}%", ha="center", fontsize=9)
    ax.set_ylim(0, max(118, max(tops) + 14))
    ax.set_xlabel("limit cycle of mode")
    ax.set_ylabel("initial conditions (%)")
    if title:
        ax.set_title(title, fontsize=10)


# -- slow-flow phase planes (Figs 2, 3, 7) -----------------------------------------------
def _point_style(point):
    if point.stable:
        return dict(marker="o", color="k", mfc="k")
    if point.kind == "saddle":
        return dict(marker="X", color="C3", mfc="C3")
    return dict(marker="o", color="k", mfc="white")


def plot_critical_points(ax, points, plane=(0, 1), *, mirror=True, ms=7):
    """Mark critical points in a plane of modal amplitudes.

    Filled black dots are stable nodes, red crosses saddles, open dots unstable nodes or
    sources.  With ``mirror`` the copies in every quadrant are drawn as well (the slow
    flow is odd in each amplitude).
    """
    i, j = plane
    for p in points:
        a, b = float(p.amplitudes[i]), float(p.amplitudes[j])
        if any(p.amplitudes[k] != 0 for k in range(len(p.amplitudes)) if k not in plane):
            continue  # not in this plane
        copies = {(sa * a, sb * b) for sa in (1, -1) for sb in (1, -1)} if mirror else {(a, b)}
        for x, y in copies:
            ax.plot([x], [y], ls="none", ms=ms, zorder=4, **_point_style(p))


def plot_amplitude_plane(ax, chain, forcing, plane=(0, 1), *, mirror=True, extent=1.3, ms=9,
                         points=None):
    """The critical points of ``(chain, forcing)`` in the plane of two modal amplitudes.

    Draws the single-mode points and the mixed-mode points of the pair ``plane``
    (0-based modes; :func:`saf_core.averaging.critical.axial_points`, :func:`~saf_core.averaging.critical.mixed_points`)
    with :func:`plot_critical_points`, the origin as an open dot, and axis limits of
    ``extent`` times each mode's single-mode amplitude ``A_k*``: symmetric with the
    mirrored copies (``mirror=True``), else the first quadrant only.

    Returns
    -------
    CriticalPoints
        The points drawn (``points`` if given), e.g. for their labels.
    """
    i, j = plane
    if points is None:
        points = axial_points(chain, forcing) + mixed_points(chain, forcing, modes=(i + 1, j + 1))
    plot_critical_points(ax, points, plane=plane, mirror=mirror, ms=ms)
    ax.plot([0], [0], "o", mfc="white", color="k")
    A_star = np.nan_to_num(axial_amplitudes(chain, forcing))
    fallback = A_star.max() if A_star.max() > 0 else 1.0   # a mode without a cycle
    for k, set_lim in ((i, ax.set_xlim), (j, ax.set_ylim)):
        size = A_star[k] if A_star[k] > 0 else fallback
        set_lim(-extent * size if mirror else -0.05 * size, extent * size)
    if mirror:
        ax.axhline(0, color="0.8", lw=0.8)
        ax.axvline(0, color="0.8", lw=0.8)
    ax.set_xlabel(f"$A_{i + 1}$")
    ax.set_ylabel(f"$A_{j + 1}$")
    return points


def plot_phase_portrait(ax, sf, extent, *, points=(), plane=(0, 1), n_grid: int = 41,
                        density: float = 1.1, others=None):
    """Slow-flow phase portrait in a plane of modal amplitudes (Fig 2, lower row).

    Parameters
    ----------
    ax : matplotlib Axes
    sf : saf_core.SlowFlow
        The slow flow; its ``rhs`` is evaluated on the grid.
    extent : (float, float)
        Half-widths of the plotted window along the two amplitudes.
    points : sequence of CriticalPoint
        Critical points to mark (see :func:`plot_critical_points`).
    plane : (int, int)
        0-based indices of the two amplitudes shown; the others are held at ``others``.
    n_grid : int
        Grid points per axis.
    density : float
        Streamline density.
    others : array_like, optional
        Values of the amplitudes not shown (default 0).
    """
    i, j = plane
    a = np.linspace(-extent[0], extent[0], n_grid)
    b = np.linspace(-extent[1], extent[1], n_grid)
    X, Y = np.meshgrid(a, b)
    A = np.zeros(X.shape + (sf.n,)) if others is None else np.broadcast_to(
        np.asarray(others, float), X.shape + (sf.n,)).copy()
    A[..., i], A[..., j] = X, Y
    rate = sf.rhs(A)
    U, V = rate[..., i] / extent[0], rate[..., j] / extent[1]
    speed = np.hypot(U, V)
    ax.streamplot(a, b, rate[..., i], rate[..., j], density=density, color=np.log10(speed + 1e-30),
                  cmap="Blues", linewidth=0.7, arrowsize=0.8)
    plot_critical_points(ax, points, plane)
    ax.set_xlim(-extent[0], extent[0])
    ax.set_ylim(-extent[1], extent[1])
    ax.set_xlabel(f"$A_{i + 1}$")
    ax.set_ylabel(f"$A_{j + 1}$")


def plot_modal_envelopes(ax, t, amplitudes, *, A_star=None, slow=None, labels=None):
    """Modal amplitudes of a simulation against time, with the predicted limit cycles.

    Parameters
    ----------
    ax : matplotlib Axes
    t : array_like
        Times.
    amplitudes : array_like (n, len(t))
        Modal amplitudes (``saf_core.modal_amplitudes``).
    A_star : array_like (n,), optional
        Single-mode limit-cycle amplitudes drawn as dotted lines.
    slow : (t, A) pair, optional
        A slow-flow trajectory drawn dashed on top.
    """
    amplitudes = np.asarray(amplitudes)
    for k, row in enumerate(amplitudes):
        label = labels[k] if labels else f"$A_{k + 1}$"
        ax.plot(t, row, color=mode_color(k + 1), lw=0.9, label=label)
        if A_star is not None and np.isfinite(A_star[k]):
            ax.axhline(A_star[k], color=mode_color(k + 1), ls=":", lw=1)
    if slow is not None:
        ts, As = slow
        for k, row in enumerate(np.asarray(As)):
            ax.plot(ts, np.abs(row), color=mode_color(k + 1), ls="--", lw=1.2)
    ax.set_xlabel("$t$")
    ax.set_ylabel("modal amplitude")


# -- stability maps (Figs 4, 5, 8(d)) -------------------------------------------------
def _evenly_spaced(v) -> bool:
    """At least two increasing values with equal steps (to rounding)."""
    if v.size < 2:
        return False
    step = np.diff(v)
    return bool(step[0] > 0 and np.allclose(step, step[0], rtol=1e-9, atol=0))


def plot_category_map(ax, x, y, categories, *, order=None, colors=None, names=("x", "y"),
                      annotate: bool = True, legend: bool = True):
    """Colour a 2-D grid of categorical labels (stability codes, saddle types, ...).

    Parameters
    ----------
    ax : matplotlib Axes
    x, y : array_like
        Grid values along columns and rows.
    categories : array_like of str, shape (len(y), len(x))
        The label of each grid point (e.g. ``StabilityMap.code``).
    order : sequence of str, optional
        Labels in legend order; by default sorted.
    colors : dict, optional
        ``{label: colour}``.
    names : (str, str)
        Axis labels.
    annotate : bool
        Write each label once near the centre of its region.
    legend : bool
        Draw a legend.

    Returns
    -------
    list of str
        The labels in colour order.

    Notes
    -----
    On an evenly spaced grid the cells are drawn as an image (``imshow``, one pixel per
    cell, nearest-neighbour), much cheaper to draw than the equal ``pcolormesh`` of
    ``shading="nearest"`` used otherwise; both put the cell edges halfway between the
    grid values.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from saf_core.plotting import plot_category_map
    >>> fig, ax = plt.subplots()
    >>> plot_category_map(ax, [0, 1, 2], [0, 1], [["a", "b", "b"], ["a", "a", "c"]],
    ...                   order=["b", "a"], annotate=False)
    ['b', 'a', 'c']
    >>> ax.get_xlim(), ax.images[0].get_array().tolist()   # cell edges, colour indices
    ((np.float64(-0.5), np.float64(2.5)), [[1.0, 0.0, 0.0], [1.0, 1.0, 2.0]])
    >>> plt.close(fig)
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cats = np.asarray(categories, dtype=object)
    flat = cats.ravel().tolist()
    present = sorted(set(flat))
    order = [c for c in (order or present) if c in present] + [c for c in present if c not in (order or [])]
    palette = colors or {}
    default = [f"C{k}" for k in range(10)] + ["0.8", "0.6", "0.4"]
    cols = [palette.get(c, default[k % len(default)]) for k, c in enumerate(order)]
    colour_of = {c: float(k) for k, c in enumerate(order)}
    index = np.array([colour_of[c] for c in flat]).reshape(cats.shape)
    x, y = np.asarray(x, float), np.asarray(y, float)
    style = dict(cmap=ListedColormap(cols), vmin=-0.5, vmax=len(order) - 0.5, alpha=0.85)
    if _evenly_spaced(x) and _evenly_spaced(y):
        dx, dy = x[1] - x[0], y[1] - y[0]
        ax.imshow(index, origin="lower", interpolation="nearest", aspect="auto",
                  extent=(x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2),
                  **style)
    else:
        ax.pcolormesh(x, y, index, shading="nearest", **style)
    if annotate:
        X, Y = np.meshgrid(x, y)
        for k, c in enumerate(order):
            mask = index == k
            if c and mask.sum() > 3:
                ax.text(np.median(X[mask]), np.median(Y[mask]), c, ha="center", va="center",
                        fontsize=10, bbox=dict(fc="white", alpha=0.6, lw=0))
    if legend:
        ax.legend(handles=[Patch(color=col, label=c or "none") for c, col in zip(order, cols)],
                  fontsize=9, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    ax.set_xlabel(f"${names[0]}$")
    ax.set_ylabel(f"${names[1]}$")
    return order


#: Markers of the cells whose simulated modes differ from the prediction, by reason.
REASON_MARKERS = {"tiny basin": ("o", "white"), "mixed-mode attractor": ("P", "#9e9ac8"),
                  "locked pair": ("s", "#e6550d"), "near resonance": ("s", "#e6550d"),
                  "slow transient": ("^", "#fdd0a2"), "amplitude off": ("D", "#c7e9c0"),
                  "unexplained": ("X", "red")}


def plot_simulated_map(axes, frame, x, y, modes, *, boundaries, names=("x", "y"), labels=None):
    """Simulated fraction of each mode over a map (one axis per mode), with the
    predicted stability boundaries on top and the disagreeing cells marked.

    ``frame`` is a map store (:mod:`saf_core.studies.simulated_maps`) with columns
    ``names[0], names[1]`` (axis ``labels``, TeX, default the names), ``f_mode<k>``,
    ``agree`` and ``reason``; ``x, y`` are its cell centres; ``boundaries`` maps each
    mode to curves ``[(bx, by), ...]``
    (:func:`saf_core.studies.simulated_maps.prediction_boundaries`), drawn in black on that
    mode's axis.  A cell with a disagreement shows the marker of its first reason
    (:data:`REASON_MARKERS`).  Returns the last image (for a colour bar).
    """
    labels = names if labels is None else labels
    dx, dy = (x[1] - x[0] if len(x) > 1 else 1.0), (y[1] - y[0] if len(y) > 1 else 1.0)
    extent = (x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2)
    col = np.clip(np.round((frame[names[0]].to_numpy() - x[0]) / dx).astype(int), 0, len(x) - 1)
    row = np.clip(np.round((frame[names[1]].to_numpy() - y[0]) / dy).astype(int), 0, len(y) - 1)
    image = None
    for ax, k in zip(axes, modes):
        grid = np.full((len(y), len(x)), np.nan)
        grid[row, col] = frame.get(f"f_mode{k}", np.full(len(frame), np.nan))
        image = ax.imshow(grid, origin="lower", extent=extent, vmin=0, vmax=1, cmap="Blues",
                          aspect="auto", interpolation="nearest")
        for bx, by in boundaries.get(k, []):
            ax.plot(bx, by, "k-", lw=1.3)
        ax.set_xlim(extent[:2])
        ax.set_ylim(extent[2:])
        ax.set_title(f"mode {k}", fontsize=10)
        ax.set_xlabel(f"${labels[0]}$")
        ax.set_ylabel(f"${labels[1]}$")
    bad = frame[~frame["agree"].astype(bool)]
    first = bad["reason"].str.split(";").str[0]
    for reason, (marker, color) in REASON_MARKERS.items():
        cells = bad[first == reason]
        for ax in axes:
            ax.plot(cells[names[0]], cells[names[1]], marker, mfc=color, mec="k", ms=5,
                    ls="none", label=reason if ax is axes[0] and len(cells) else None)
    return image
