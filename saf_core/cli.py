"""Command line: ``saf`` (or ``python -m saf_core``).

Subcommands::

    saf info   --masses 1 0.05 --stiffnesses 1 0.79 --beta 0.02 --forcing sign --eps 0.02
    saf design --q 1.067 0.422 --beta 0.02
    saf design --q-tilde - 1.55 - 1.55 --eps 0.05 --beta 0.02      (- = free entry)
    saf basins --q 1.14 1.19 --beta 0.02 --eps 0.02 --n-ics 200
    saf sweep  --axis 0.1 3 4 --axis 0.1 3 4 --beta 0.02 --n-ics 100 --out results.parquet
    saf orbit  --q 1.067 0.422 --beta 0.02      (exact cycles and Floquet multipliers)
    saf maps   --fidelity ci --planes sign --out-dir maps/
    saf maps   --fidelity full --scheduler tcp://node017:8786       (on a dask cluster)

``sweep`` and ``maps`` run their points on a local process pool (``--workers``), or on
a dask cluster: ``--scheduler tcp://HOST:PORT`` or, when it is not given, the
``SAF_SCHEDULER`` environment variable (``--scheduler local`` ignores it).  The client
(this process) alone writes the store; see ``saf_core.studies.cluster``.

A chain is given either physically (``--masses``/``--stiffnesses``) or by its modal
ratios (``--q`` for sign forcing, ``--q-tilde`` for Heaviside forcing, designed with
:mod:`saf_core.design`; ``--resonance-tol 0.2`` keeps the designed frequencies well
apart, which the averaged predictions need; ``--screen`` sets the designer's
locking-width screen: ``prefer``, the default, ``require`` or ``off``).

Exit codes: 0 done; 2 a bad argument or a store that cannot be used (damaged, made with
other settings, or in use by another run; one line on stderr naming it, no usage block;
also an unreachable scheduler or workers that differ from this client); 1 an I/O failure
(a store that cannot be written, a full disk, the scheduler lost mid-run; one line); 130
interrupted by Ctrl-C (one line; a sweep or map keeps its finished points and resumes
when run again).  Every check of the arguments, design options included, runs before
any work.
No traceback is printed.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

CHAIN_HELP = "chain: --masses/--stiffnesses, or --q (sign) / --q-tilde (Heaviside)"
DESIGN_HELP = "chain to design: --q (sign) or --q-tilde (Heaviside)"
#: ``screen`` values of the designer (saf_core.design.search.SCREEN_MODES, not imported here so
#: that ``saf --help`` starts without the numerics).
SCREEN_MODES = ("prefer", "require", "off")
#: Largest sweep grid the CLI accepts (points); larger grids are split into several runs.
MAX_GRID_POINTS = 100_000


class _Parser(argparse.ArgumentParser):
    """Bad arguments: one line ``saf CMD: error: ...`` and exit 2, without the usage block."""

    def error(self, message):
        prog = self.prog if self.prog.startswith("saf") else f"saf {self.prog}"
        self.exit(2, f"{prog}: error: {' '.join(message.split())}\n")


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid float value: {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _float_or_free(text: str):
    if text in ("-", "free", "none", "None"):
        return None
    try:
        return _finite_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected a finite number or '-', got {text!r}") from None


def _add_chain(p, physical=True):
    g = p.add_argument_group(CHAIN_HELP if physical else DESIGN_HELP)
    if physical:
        g.add_argument("--masses", type=_finite_float, nargs="+", metavar="M",
                       help="masses m_1..m_n (m_n carries the forcing)")
        g.add_argument("--stiffnesses", type=_finite_float, nargs="+", metavar="K",
                       help="stiffnesses k_1..k_n (k_1 ties m_1 to the ground)")
    g.add_argument("--q", type=_finite_float, nargs="+", metavar="Q",
                   help="sign-forcing ratios q_1..q_{n-1} (designs an n-mass chain)")
    g.add_argument("--q-tilde", type=_float_or_free, nargs="+", metavar="QT",
                   help="Heaviside ratios q~_1..q~_n, '-' for a free entry")
    g.add_argument("--beta", type=_finite_float, default=0.02, help="damping C = beta*K (0.02)")
    _add_design_rules(g)


def _add_design_rules(g):
    g.add_argument("--resonance-tol", type=_finite_float, default=None,
                   help="designs: keep frequency ratios this far from odd integers")
    g.add_argument("--screen", choices=SCREEN_MODES, default=None,
                   help="designs: the locking-width screen (default prefer; off: the "
                        "designer before it)")


def _add_forcing(p, default=None):
    g = p.add_argument_group("forcing")
    g.add_argument("--forcing", choices=("sign", "heaviside"), default=default,
                   help="default: sign, or heaviside with --q-tilde")
    g.add_argument("--eps", type=_finite_float, default=None,
                   help="forcing strength (0.02 sign, 0.05 Heaviside)")
    g.add_argument("--x0", type=_finite_float, default=0.03, help="Heaviside offset x0 (0.03)")


def _check_out(args, overwrite_exists=True):
    """``--out``: known suffix, existing writable folder; checked before any work."""
    from .studies.store import store_path

    path = store_path(args.out, "out")
    if not overwrite_exists and path.exists() and not args.overwrite:
        raise ValueError(f"`out` {args.out!r} exists; pass --overwrite to replace it")
    return path


def _forcing_kind(args):
    if args.forcing:
        return args.forcing
    return "heaviside" if getattr(args, "q_tilde", None) else "sign"


def _make_forcing(args):
    import saf_core as saf

    kind = _forcing_kind(args)
    eps = args.eps if args.eps is not None else (0.02 if kind == "sign" else 0.05)
    if kind == "sign":
        return saf.SignForcing(eps)
    return saf.HeavisideForcing(eps, args.x0)


def _make_chain(args, forcing=None):
    import saf_core as saf

    given = [name for name in ("masses", "q", "q_tilde") if getattr(args, name, None)]
    if len(given) != 1:
        raise ValueError(f"give exactly one chain: {CHAIN_HELP}")
    if getattr(args, "masses", None) is not None:
        if args.stiffnesses is None:
            raise ValueError("`stiffnesses` are required with `masses`")
        return saf.Chain(masses=args.masses, stiffnesses=args.stiffnesses, beta=args.beta)
    options = _design_options(args)
    if args.q:
        return saf.design_for_q(args.q, beta=args.beta, **options)
    eps = forcing.eps if forcing is not None else (0.05 if args.eps is None else args.eps)
    return saf.design_for_q_tilde(args.q_tilde, eps=eps, beta=args.beta, **options)


def _design_options(args):
    given = {"resonance_tol": getattr(args, "resonance_tol", None),
             "screen": getattr(args, "screen", None)}
    return {name: value for name, value in given.items() if value is not None}


def _print_chain(ch, out):
    import pandas as pd

    frame = pd.DataFrame({"mass": ch.masses, "stiffness": ch.stiffnesses,
                          "omega": ch.omega, "Phi_n": ch.tip,
                          "damping_ratio": ch.damping_ratios,
                          "decay_time": 1 / ch.decay_rates},
                         index=pd.RangeIndex(1, ch.n + 1, name="i"))
    print(f"chain: n = {ch.n}, beta = {ch.beta:g}", file=out)
    print(frame.to_string(float_format=lambda v: f"{v:.6g}"), file=out)


def cmd_info(args, out):
    import pandas as pd

    import saf_core as saf

    forcing = _make_forcing(args)
    ch = _make_chain(args, forcing)
    _print_chain(ch, out)
    if isinstance(forcing, saf.SignForcing):
        print("q (eq. 5, Table 1): " + " ".join(f"{v:.6g}" for v in ch.q), file=out)
    else:
        print("q~ (Table 3): " + " ".join(f"{v:.6g}" for v in ch.q_tilde(forcing.eps)),
              file=out)
    points = saf.axial_points(ch, forcing)
    rows = [{"mode": p.modes[0], "A*": p.amplitudes[p.modes[0] - 1], "kind": p.kind,
             "stable": p.stable, "max_eigenvalue": float(np.max(np.real(p.eigenvalues)))}
            for p in points]
    print(f"forcing: {forcing}", file=out)
    if rows:
        print("axial critical points (single-mode limit cycles):", file=out)
        print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.6g}"),
              file=out)
    print(f"stability code: {saf.stability_code(ch, forcing)}", file=out)
    return 0


def cmd_design(args, out):
    import saf_core as saf

    if args.q_tilde and args.eps is None:
        args.eps = 0.05
    if args.eps is not None:
        saf.HeavisideForcing(args.eps, 0.0)      # checks `eps` before designing
    ch = _make_chain(args)
    _print_chain(ch, out)
    print(f"masses: {' '.join(f'{v:.10g}' for v in ch.masses)}", file=out)
    print(f"stiffnesses: {' '.join(f'{v:.10g}' for v in ch.stiffnesses)}", file=out)
    if args.q:
        print("q: " + " ".join(f"{v:.10g}" for v in ch.q), file=out)
        print(f"stability code (sign): {saf.stability_code(ch, saf.SignForcing(0.02))}",
              file=out)
    else:
        print("q~: " + " ".join(f"{v:.10g}" for v in ch.q_tilde(args.eps)), file=out)
    return 0


def cmd_basins(args, out):
    import saf_core as saf

    path = _check_out(args, overwrite_exists=False) if args.out else None
    forcing = _make_forcing(args)
    ch = _make_chain(args, forcing)
    settings = saf.BasinSettings(n_ics=args.n_ics, seed=args.seed, scheme=args.scheme,
                                 t_max=args.t_max)
    bf = saf.basin_fractions(ch, forcing, settings=settings, n_workers=args.workers,
                             progress=not args.no_progress)
    print(f"{bf.n_ics} initial conditions ({args.scheme}), stability code "
          f"{saf.stability_code(ch, forcing)}; label k = mode-k limit cycle, 0 = other, "
          "-1 = diverged", file=out)
    print(bf.to_frame().to_string(index=False, float_format=lambda v: f"{v:.4f}"), file=out)
    if path is not None:
        from .studies.store import jsonable, write_store

        identity = jsonable({"command": "basins", "chain": repr(ch), "forcing": repr(forcing),
                             "n_ics": args.n_ics, "seed": args.seed, "scheme": args.scheme,
                             "t_max": args.t_max})
        write_store(bf.per_ic_frame(), path, identity)
        print(f"per-IC results (initial conditions and outcomes) written to {args.out}",
              file=out)
    return 0


def cmd_sweep(args, out):
    from .studies.sweeps import BasinStudy, CodeStudy, ChainFromQ, ChainFromQTilde, sweep

    kind = args.forcing or "sign"
    _check_out(args)
    axes = []
    for start, stop, num in args.axis:
        if num != int(num) or num < 1:
            raise ValueError(f"`axis` point count must be a positive integer, got {num:g}")
        axes.append((start, stop, int(num)))
    size = int(np.prod([num for _, _, num in axes], dtype=object))
    if size > MAX_GRID_POINTS:
        raise ValueError(f"`axis` grid has {size} points, more than {MAX_GRID_POINTS}: "
                         "split it into several sweeps")
    axes = [np.linspace(start, stop, num) for start, stop, num in axes]
    grid = [tuple(p) for p in np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T]
    eps = args.eps if args.eps is not None else (0.02 if kind == "sign" else 0.05)
    if kind == "sign":
        build = ChainFromQ(beta=args.beta, eps=eps, design=_design_options(args))
    else:
        modes = tuple(args.modes) if args.modes else (2, 4)
        if len(modes) != len(axes):
            raise ValueError(f"`modes` must name one mode per --axis, got {modes}")
        build = ChainFromQTilde(n=args.n, modes=modes, eps=eps, beta=args.beta, x0=args.x0,
                            design=_design_options(args))
    study = CodeStudy() if args.study == "code" else BasinStudy(n_ics=args.n_ics,
                                                                seed=args.seed)
    with _cluster(args, out) as client:
        df = sweep(grid, build, study, executor=client, n_workers=args.workers,
                   store=args.out, overwrite=args.overwrite, progress=not args.no_progress)
    print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"), file=out)
    print(f"{len(df)} points in {args.out}", file=out)
    return 0


def cmd_orbit(args, out):
    import pandas as pd

    import saf_core as saf
    from saf_core.orbits.floquet import crossing_kind

    forcing = _make_forcing(args)
    ch = _make_chain(args, forcing)
    found = saf.periodic_orbits(ch, forcing)
    _print_chain(ch, out)
    print(f"forcing: {forcing}", file=out)
    A_star = saf.axial_amplitudes(ch, forcing)
    rows = []
    for mode in range(1, ch.n + 1):
        orbits = found.by_mode(mode)
        if not orbits:
            rows.append({"mode": mode, "cycle": "none"})
        for o in orbits:
            mu = o.multipliers
            rows.append({"mode": mode, "cycle": "stable" if o.stable else "unstable",
                         "period": o.period,
                         "period/(2pi/omega_k)": o.period * ch.omega[mode - 1] / (2 * np.pi),
                         "switches": o.n_switches, "max|mu|": o.max_multiplier,
                         "leading": crossing_kind(mu),
                         "A_k/A_k*": o.amplitudes[mode - 1] / A_star[mode - 1],
                         "grazing_margin": o.grazing_margin})
    print("exact periodic orbits (Floquet multipliers from saltation matrices):", file=out)
    print(pd.DataFrame(rows).to_string(index=False, na_rep="",
                                       float_format=lambda v: f"{v:.6g}"), file=out)
    for mode, why in found.reasons.items():
        print(f"mode {mode}: {why}", file=out)
    print(f"exact stability code: {saf.exact_stability_code(ch, forcing)} "
          f"(averaged, Tables 1-3: {saf.stability_code(ch, forcing)}; N = no cycle)", file=out)
    return 0


#: Grid of ``saf maps --fidelity full`` (the book's maps; ``ci``: ``CI_GRID``).
MAP_GRIDS = {"full": {"n_cells": 30, "n_ics": 200}}


def cmd_maps(args, out):
    import time

    from .studies.simulated_maps import CI_GRID, MapSettings, agreement_summary, simulated_map
    from .studies.store import store_path

    folder = args.out_dir
    stores = {plane: store_path(f"{folder}/maps_{plane}.parquet", "out_dir")
              for plane in args.planes}
    settings = {}
    for plane in args.planes:
        grid = dict(CI_GRID[plane]) if args.fidelity == "ci" else dict(MAP_GRIDS["full"])
        grid.update({k: v for k, v in (("n_cells", args.n_cells), ("n_ics", args.n_ics))
                     if v is not None})
        settings[plane] = MapSettings.for_plane(plane, **grid)
    from .studies.map_reasons import exact_map, explain_map, explanation_summary, write_exact
    from .studies.simulated_maps import read_map

    with _cluster(args, out) as client:
        for plane in args.planes:
            start = time.perf_counter()
            if args.exact_only:
                frame, settings[plane] = read_map(stores[plane])
            else:
                frame = simulated_map(settings[plane], store=stores[plane], executor=client,
                                      n_workers=args.workers, progress=not args.no_progress)
                print(f"{plane}: {len(frame)} cells in {time.perf_counter() - start:.1f} s "
                      f"({stores[plane]});", agreement_summary(frame), file=out, flush=True)
            # the exact codes of the cells' own chains, next to the store (issue #18)
            start = time.perf_counter()
            exact = exact_map(frame, settings[plane], n_workers=args.workers or 1)
            path = write_exact(exact, stores[plane])
            print(f"{plane}: exact codes of {len(exact)} cells in "
                  f"{time.perf_counter() - start:.1f} s ({path});",
                  explanation_summary(explain_map(frame, settings[plane], exact)),
                  file=out, flush=True)
    return 0


class _cluster:
    """``with _cluster(args, out) as client``: None (the local pool) or a checked client
    of ``--scheduler`` / ``SAF_SCHEDULER``, closed at the end."""

    def __init__(self, args, out):
        import os

        self.address = args.scheduler or os.environ.get("SAF_SCHEDULER", "").strip() or None
        if self.address == "local":
            self.address = None
        if self.address is not None and args.workers is not None:
            raise ValueError("`workers` counts local processes: give --workers or "
                             "--scheduler (SAF_SCHEDULER), not both (--scheduler local "
                             "ignores SAF_SCHEDULER)")
        self.timeout, self.out, self.client = args.scheduler_timeout, out, None

    def __enter__(self):
        if self.address is None:
            return None
        from .studies.cluster import connect_scheduler, describe_cluster

        _silence_dask_logging()
        try:
            self.client = connect_scheduler(self.address, timeout=self.timeout)
            print(describe_cluster(self.client), file=self.out, flush=True)
        except BaseException:
            self.__exit__()
            raise
        return self.client

    def __exit__(self, *exc):
        if self.client is not None:
            try:
                self.client.close(timeout=self.timeout)
            except Exception:  # noqa: BLE001 - a lost scheduler: nothing left to close
                pass
            self.client = None
        return False


def _silence_dask_logging():
    """dask's own log lines (tracebacks of a lost connection, also from its background
    thread after the client is closed) would bury the one line main() prints: the
    process that runs the CLI does not show them."""
    import logging

    try:
        import distributed  # noqa: F401 - creates its loggers
    except ImportError:     # connect_scheduler says what to install
        return

    names = ["distributed", "tornado", "asyncio"]
    names += [n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]
    for name in names:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _add_scheduler(p):
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the points on this dask scheduler's workers (default: "
                        "$SAF_SCHEDULER, else local processes; 'local' ignores it)")
    p.add_argument("--scheduler-timeout", type=_finite_float, default=10.0, metavar="S",
                   help="seconds to wait for the scheduler and a first worker (10)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="saf", description="Spring-mass chains under discontinuous tip forcing "
        "(Choudhury & Ganesh): modal data, stability codes, exact simulation, basins.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("info", help="modal data, q values, axial points, stability code")
    _add_chain(p)
    _add_forcing(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("orbit", help="exact limit cycles of every mode and their Floquet "
                       "multipliers")
    _add_chain(p)
    _add_forcing(p)
    p.set_defaults(func=cmd_orbit)

    p = sub.add_parser("design", help="a chain for given q (sign) or q~ (Heaviside) values")
    _add_chain(p, physical=False)
    p.add_argument("--eps", type=_finite_float, default=None,
                   help="Heaviside eps for --q-tilde (0.05)")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("basins", help="basin fractions of the single-mode limit cycles")
    _add_chain(p)
    _add_forcing(p)
    p.add_argument("--n-ics", type=int, default=200, help="number of initial conditions (200)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the initial conditions (0)")
    p.add_argument("--scheme", choices=("paper", "uniform"), default="paper",
                   help="sampling of the initial conditions (paper: near origin + boundary)")
    p.add_argument("--t-max", type=_finite_float, default=40.0,
                   help="time limit, slowest decay times (40)")
    p.add_argument("--workers", type=int, default=None, help="threads (default: all cores)")
    p.add_argument("--out", default=None,
                   help="per-IC table (.csv or .parquet): initial conditions and outcomes")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_basins)

    p = sub.add_parser("sweep", help="basin fractions (or codes) over a grid of q or q~")
    p.add_argument("--axis", type=_finite_float, nargs=3, action="append", required=True,
                   metavar=("START", "STOP", "NUM"),
                   help="one per grid coordinate: NUM values from START to STOP")
    p.add_argument("--beta", type=_finite_float, default=0.02, help="damping C = beta*K (0.02)")
    _add_design_rules(p)
    _add_forcing(p, default="sign")
    p.add_argument("--n", type=int, default=4, help="Heaviside: number of masses (4)")
    p.add_argument("--modes", type=int, nargs="+", help="Heaviside: modes of the axes (2 4)")
    p.add_argument("--study", choices=("basins", "code"), default="basins",
                   help="per point: basin fractions, or only the stability code")
    p.add_argument("--n-ics", type=int, default=100, help="basins: initial conditions per point")
    p.add_argument("--seed", type=int, default=0, help="basins: random seed (0)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    _add_scheduler(p)
    p.add_argument("--out", default="results.parquet",
                   help="store (.parquet or .csv) in an existing folder; resumed if it exists")
    p.add_argument("--overwrite", action="store_true",
                   help="discard an existing store (e.g. made with other settings)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("maps", help="the paper's stability maps recomputed by simulation")
    p.add_argument("--fidelity", choices=("full", "ci"), default="full",
                   help="full: the book's 30 x 30 x 200 maps; ci: the ci build's coarse grids")
    p.add_argument("--planes", nargs="+", choices=("sign", "heaviside"),
                   default=["sign", "heaviside"], help="which maps (both)")
    p.add_argument("--n-cells", type=int, default=None, help="cells per axis (the fidelity's)")
    p.add_argument("--n-ics", type=int, default=None,
                   help="initial conditions per cell (the fidelity's)")
    p.add_argument("--out-dir", default=".",
                   help="existing folder of the stores maps_PLANE.parquet (+ .json settings)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--exact-only", action="store_true",
                   help="only the exact codes of the stores' cells (maps_PLANE_exact.csv)")
    _add_scheduler(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_maps)
    return parser


def main(argv=None, out=None) -> int:
    """Entry point of ``saf``; returns the exit code (2 for bad arguments)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    out = sys.stdout if out is None else out

    def fail(code, what, exc=None):
        text = what if exc is None else f"{what}{' '.join(str(exc).split()) or type(exc).__name__}"
        print(f"saf {args.command}: {text}", file=sys.stderr)
        return code

    try:
        return args.func(args, out)
    except (ValueError, TypeError) as exc:   # saf_core's argument errors, incl. DesignError
        return fail(2, "error: ", exc)
    except KeyboardInterrupt:
        kept = {"sweep": " (finished points are kept in the store)",
                "maps": " (finished cells are kept in the stores)"}.get(args.command, "")
        return fail(130, f"interrupted{kept}")
    except MemoryError:
        return fail(1, "error: out of memory (a smaller grid or fewer initial conditions?)")
    except OSError as exc:
        return fail(1, "error: ", exc)
    except Exception as exc:  # never a traceback: one line, naming the failure
        return fail(1, f"internal error ({type(exc).__name__}): ", exc)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
