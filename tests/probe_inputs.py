"""Hostile-user probes of saf_core: bad inputs on the API and CLI, injected faults on stores.

Run ``python tests/probe_inputs.py`` (from the repository root; add ``--quick`` for the
subset the tests use).  It prints, and returns as a dict from :func:`main`:

* inputs: probes tried / clear error (ValueError or TypeError naming the argument in
  backticks, or for the CLI exit 2 with exactly one stderr line naming it) / other
  (anything else), the others split into *bad* (an error that does not name the argument
  or comes from deep inside: a raw exception, a traceback, a wrong exit code) and *worst*
  (a hang past the time limit, a silent non-finite result, a wrong answer served
  silently -- see :func:`severity`);
* faults: injected / survived.  A fault survives when nothing finished is lost and
  nothing wrong is served: a killed sweep resumes to a store byte-identical to an
  uninterrupted run; a cut or byte-flipped store is refused naming the file (or, for a
  flip that changes no data, reads back identical); a second writer is refused at once;
  a store from other settings is refused naming the setting.
"""
from __future__ import annotations

import functools
import io
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from contextlib import redirect_stderr
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import saf_core as saf  # noqa: E402
from saf_core.cli import main as cli_main  # noqa: E402
from saf_core import CodeStudy, ChainFromQ, ChainFromQTilde, read_store, sweep  # noqa: E402

#: Hostile values tried for every argument.
POOL = [None, "", "a", "1.0", True, math.nan, math.inf, -math.inf, -1, 0, -0.0, 1e-320,
        1e308, -1e308, 1.5, 2**70, -2**70, 1 + 2j, [], [math.nan], [1, math.nan], [[1.0]],
        {}, object(), np.array([1.0, 2.0]), [1e-300, 1.0]]
TIME_LIMIT = 30.0


def _chain():
    return saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)


class FixedLabeller:
    """A user labeller (the protocol of :class:`saf_core.LimitCycleLabeller`) whose
    ``label_states`` returns ``output`` as it is, whatever the states."""

    def __init__(self, output):
        self.output = output

    def label_states(self, x, v, frequency=None):
        return self.output


def labeller_output(labeller):
    """A basin study of one initial condition (one block of one state) with a user labeller
    returning ``labeller``: the protocol's check of a labeller's output."""
    return saf.basin_fractions(_chain(), saf.SignForcing(0.02), saf.BasinSettings(n_ics=1), n_workers=1,
                               labeller=FixedLabeller(labeller), progress=False).counts


class WrongAnswer(AssertionError):
    """A result that is finite but wrong (served silently): the worst kind."""


#: The cheap design whose disk-cache entry :func:`design_cache_entry` replaces.
CACHE_TARGET = [1.2345]
CACHE_OPTIONS = dict(beta=0.02, resonance_tol=0.2, screen="off", n_starts=1)
_cache_calls = [0]


def _cache_file(options):
    """The disk-cache file of ``design_for_q(CACHE_TARGET, **options)`` and how its records
    hold a value (``record(value)``)."""
    from saf_core.design import cache

    if hasattr(cache, "entry_path"):
        path = cache.entry_path(saf.design_for_q, CACHE_TARGET, **options)
        key = cache._disk_key(*cache._memo_key(CACHE_TARGET, options))
        fingerprint = saf.design_for_q.disk_cache.fingerprint
        return path, lambda value: {"fingerprint": fingerprint, "key": key, "value": value}
    # before the records were verified: the file held the value itself
    disk = cache.disk_cache.DiskCache("designs/design_for_q", cache.DESIGN_FINGERPRINT)
    items = sorted(options.items())
    return disk._path([list(CACHE_TARGET), [list(i) for i in items]]), lambda value: value


def _with_cache_dir(call):
    old = os.environ.get("SAF_CACHE_DIR")
    os.environ["SAF_CACHE_DIR"] = _CACHE_DIR
    try:
        return call()
    finally:
        if old is None:
            os.environ.pop("SAF_CACHE_DIR", None)
        else:
            os.environ["SAF_CACHE_DIR"] = old


def design_cache_entry(masses, stiffnesses, beta, warnings):
    """Put ``{masses, stiffnesses, beta, warnings}`` in the disk cache as the design of a
    cheap call never made before in this process (a new ``seed``, which its single start
    ignores), design, and check what is served: a chain whose own ``q``, from its masses
    and stiffnesses, is the target (else :class:`WrongAnswer`)."""
    _cache_calls[0] += 1
    options = dict(CACHE_OPTIONS, seed=_cache_calls[0])

    def call():
        path, record = _cache_file(options)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(record({"masses": masses, "stiffnesses": stiffnesses,
                                           "beta": beta, "warnings": warnings}), default=repr))
        return saf.design_for_q(CACHE_TARGET, **options)

    served = _with_cache_dir(call)
    own = saf.Chain(served.masses, served.stiffnesses, served.beta).q
    if not np.allclose(own, CACHE_TARGET, rtol=1e-10, atol=0):
        raise WrongAnswer(f"served a chain with q = {own.tolist()} for {CACHE_TARGET}")
    return served.q


_CACHE_DIR = tempfile.mkdtemp(prefix="saf-probe-cache-")


def _valid_cache_value():
    ch = _with_cache_dir(lambda: saf.design_for_q(CACHE_TARGET, **CACHE_OPTIONS))
    return dict(masses=ch.masses.tolist(), stiffnesses=ch.stiffnesses.tolist(), beta=ch.beta,
                warnings=[])


def entry_points():
    """``name -> (callable, {argument: valid value})`` of the public API."""
    from concurrent.futures import ThreadPoolExecutor

    from saf_core.studies.simulated_maps import MapSettings, read_map, simulated_map

    ch, sign, heav = _chain(), saf.SignForcing(0.02), saf.HeavisideForcing(0.05, 0.03)
    sf = saf.SlowFlow(ch, sign)
    two = saf.two_dof_chain(1.05, 1.95, beta=0.02)
    rf = saf.ResonantSlowFlow(two, sign, modes=(1, 2), ratio=(1, 1))
    tiny = MapSettings.for_plane("sign", n_cells=1, n_ics=2, probe_ics=1,
                                 design={"n_starts": 1}, screen="off")
    return {
        "Chain": (saf.Chain, dict(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)),
        "SignForcing": (saf.SignForcing, dict(eps=0.02)),
        "HeavisideForcing": (saf.HeavisideForcing, dict(eps=0.05, x0=0.03)),
        "SlowFlow": (saf.SlowFlow, dict(chain=ch, forcing=sign, method="auto")),
        "SlowFlow.rhs": (sf.rhs, dict(A=[0.5, 0.1])),
        "SlowFlow.jacobian": (sf.jacobian, dict(A=[0.5, 0.1], tol=1e-10)),
        "SlowFlow.integrate": (sf.integrate, dict(A0=[0.5, 0.1], t_span=(0.0, 5.0),
                                                  t_eval=None, rtol=1e-6, atol=None)),
        "simulate": (saf.simulate, dict(chain=ch, forcing=sign, x0=[0.1, 0.0], v0=[0.0, 0.0],
                                        t_span=(0.0, 10.0), t_eval=None, max_switches=None,
                                        divergence_bound=None, record_switches=True)),
        "modal_amplitudes": (saf.modal_amplitudes, dict(res=(np.zeros(2), np.zeros(2)), chain=ch)),
        "axial_points": (saf.axial_points, dict(chain=ch, forcing=heav)),
        "stability_code": (saf.stability_code, dict(chain=ch, forcing=sign)),
        "mixed_points": (saf.mixed_points, dict(chain=ch, forcing=sign, modes=(1, 2))),
        "trivial_point": (saf.trivial_point, dict(chain=ch, forcing=heav)),
        "find_critical_points": (saf.find_critical_points,
                                 dict(sf=sf, n_starts=3, seed=0, bounds=None, tol=1e-10)),
        "stability_code_from_q": (saf.stability_code_from_q, dict(q=[1.067, 0.422])),
        "stability_code_from_q_tilde": (saf.stability_code_from_q_tilde,
                                        dict(q_tilde=[0.5, 1.55])),
        "stability_map_q": (saf.stability_map_q, dict(q1=[0.3, 1.0], q2=[0.5])),
        "stability_map_q_tilde": (saf.stability_map_q_tilde,
                                  dict(q_tilde2=[1.5], q_tilde4=[1.2], q_tilde_other=0.5)),
        "sample_initial_conditions": (saf.sample_initial_conditions,
                                      dict(chain=ch, forcing=sign, n=4, seed=0, scheme="paper",
                                           radius=None)),
        "BasinSettings": (saf.BasinSettings, dict(n_ics=2, seed=0, scheme="paper", t_max=4.0,
                                                  window=1.0, settle=True, settle_checks=3,
                                                  max_switches=None)),
        "basin_fractions": (saf.basin_fractions,
                            dict(chain=ch, forcing=sign, ics=None,
                                 settings=saf.BasinSettings(n_ics=2, seed=0, t_max=4.0),
                                 labeller=None, n_workers=1, progress=False)),
        "design_for_q": (saf.design_for_q, dict(q=[0.7], beta=0.02, n_starts=2, seed=0)),
        "ChainFromQ": (ChainFromQ, dict(beta=0.02, eps=0.02)),
        "ChainFromQTilde": (ChainFromQTilde, dict(n=4, modes=(2, 4), eps=0.05, beta=0.02, x0=0.03)),
        "sweep": (sweep, dict(points=[(0.3,)], build=ChainFromQ(), study=CodeStudy(), store=None,
                              n_workers=1, overwrite=False, progress=False)),
        # -- the surfaces of issue 20 ------------------------------------------------------
        "ResonantSlowFlow": (saf.ResonantSlowFlow, dict(chain=two, forcing=sign, modes=(1, 2),
                                                        ratio=(1, 1), detuning=None,
                                                        method="auto")),
        "ResonantSlowFlow.rhs": (rf.rhs, dict(A=[1.0, 0.1], psi=0.3)),
        "ResonantSlowFlow.jacobian": (rf.jacobian, dict(A=[1.0, 0.1], psi=0.3, rel_step=1e-6)),
        "ResonantSlowFlow.integrate": (rf.integrate, dict(A0=[1.0, 0.1], psi0=0.3,
                                                          t_span=(0.0, 5.0), t_eval=None,
                                                          rtol=1e-6, atol=None)),
        "ResonantSlowFlow.psi_average": (rf.psi_average, dict(A=[1.0, 0.1], nodes=16)),
        "ResonantSlowFlow.locked_points": (rf.locked_points, dict(n_psi=2, tol=1e-10)),
        "ResonantSlowFlow.locked_point_near": (rf.locked_point_near,
                                               dict(A=[14.1, 5.15], psi=1.9, tol=1e-10)),
        "near_resonances": (saf.near_resonances, dict(chain=two, forcing=sign, max_order=3,
                                                      widths=False, scan=None)),
        "resonant_stability_code": (saf.resonant_stability_code,
                                    dict(chain=two, forcing=sign, max_order=1)),
        "resonance_clusters": (saf.resonance_clusters, dict(rows=())),
        "two_dof_chain": (saf.two_dof_chain, dict(frequency_ratio=1.05, q=1.5, beta=0.02)),
        "MapSettings": (MapSettings, dict(plane="sign", n_cells=2, n_ics=4, seed=0, probe_ics=1,
                                          beta=0.02, eps=0.02, x0=0.03, options={},
                                          design={}, screen="off")),
        "MapSettings.from_stored": (MapSettings.from_stored, dict(stored=tiny.to_dict())),
        # on this process's threads: a process pool forked from a process with threads
        # running can deadlock in the child (the probe's own hang guard cannot stop it)
        "simulated_map": (functools.partial(simulated_map, executor=ThreadPoolExecutor(1)),
                          dict(settings=tiny, store=None, n_workers=None, progress=False)),
        "read_map": (read_map, dict(store=str(ROOT / "book" / "data" / "maps_sign.parquet"))),
        "labeller protocol": (labeller_output, dict(labeller=np.array([0]))),
        "design cache": (design_cache_entry, _valid_cache_value()),
    }


def _finite(value) -> bool:
    """A result counts as finite when every number in it is (NaN marks "no cycle" in
    axial amplitudes, which a valid call returns too, so results are compared with
    what the valid call returns for the same entry point)."""
    if isinstance(value, (bool, str, type(None))):
        return True
    if isinstance(value, (int, float, complex, np.number)):
        return bool(np.isfinite(value))
    if isinstance(value, np.ndarray):
        return value.dtype == object or bool(np.all(np.isfinite(value)))
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    for attr in ("amplitudes", "eigenvalues", "x", "v", "A", "t", "q", "omega"):
        if hasattr(value, attr):
            arr = np.asarray(getattr(value, attr))
            if arr.dtype != object and not np.all(np.isfinite(arr)):
                return False
    return True


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


def classify_call(fn, kwargs, name) -> str:
    """``"clear"``, ``"ok"`` (finite result) or ``"other: ..."``."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT)
    try:
        with redirect_stderr(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = fn(**kwargs)
    except _Timeout:
        return "other: hang"
    except WrongAnswer as exc:
        return f"other: wrong answer: {str(exc)[:80]}"
    except (ValueError, TypeError) as exc:
        text = str(exc)
        return "clear" if f"`{name}`" in text or name in ("chain", "ch") and "`ch" in text \
            else f"other: unnamed {type(exc).__name__}: {text[:80]}"
    except Exception as exc:  # noqa: BLE001 - the probe records anything else
        return f"other: {type(exc).__name__}: {str(exc)[:80]}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    return "ok" if _finite(result) else "other: non-finite result"


def severity(verdict: str) -> str:
    """``"good"`` (a clear error or a finite result), ``"worst"`` (a hang, a non-finite
    result, a wrong answer served silently) or ``"bad"`` (any other error)."""
    if verdict in ("clear", "ok"):
        return "good"
    if any(word in verdict for word in ("hang", "non-finite", "wrong answer")):
        return "worst"
    return "bad"


def probe_api(pool=POOL):
    tried, clear, other = 0, 0, []
    for label, (fn, valid) in entry_points().items():
        if label == "find_critical_points" or label == "basin_fractions":
            values = [v for v in pool if not isinstance(v, np.ndarray)]
        else:
            values = pool
        for arg in valid:
            for bad in values:
                kwargs = dict(valid, **{arg: bad})
                verdict = classify_call(fn, kwargs, arg)
                tried += 1
                if verdict == "clear":
                    clear += 1
                elif verdict != "ok":
                    other.append(f"{label}({arg}={bad!r}): {verdict}")
    return tried, clear, other


CLI_PROBES = [
    (["info", "--masses", "1", "-0.05", "--stiffnesses", "1", "0.79"], "masses"),
    (["info", "--masses", "1e308", "1", "--stiffnesses", "1", "1"], "masses"),
    (["info", "--masses", "1e-308", "1", "--stiffnesses", "1", "1"], "masses"),
    (["info", "--masses", "1", "1", "--stiffnesses", "1e-300", "1"], "stiffnesses"),
    (["info", "--masses", "1", "0.05", "--stiffnesses", "1", "0.79", "--beta", "1e308"], "beta"),
    (["info", "--masses", "1", "0.05"], "stiffnesses"),
    (["info", "--beta", "abc", "--q", "0.3"], "beta"),
    (["info", "--q", "nan"], "q"),
    (["info", "--q", "0.3", "--eps", "-1"], "eps"),
    (["info", "--q", "0.3", "--forcing", "square"], "forcing"),
    (["info", "--q-tilde", "x"], "q-tilde"),
    (["design", "--q", "-1"], "q"),
    (["design", "--q-tilde", "1.5", "--eps", "0"], "eps"),
    (["design", "--q", "0.7", "--resonance-tol", "-1"], "resonance_tol"),
    (["design", "--masses", "1"], "masses"),
    (["basins", "--q", "0.3", "--n-ics", "0", "--no-progress"], "n_ics"),
    (["basins", "--q", "0.3", "--seed", "-1", "--no-progress"], "seed"),
    (["basins", "--q", "0.3", "--workers", "0", "--no-progress"], "n_workers"),
    (["basins", "--q", "0.3", "--t-max", "-1", "--no-progress"], "t_max"),
    (["basins", "--q", "0.3", "--out", "x.txt", "--no-progress"], "out"),
    (["basins", "--q", "0.3", "--out", "/nonexistent-dir/x.csv", "--no-progress"], "out"),
    (["sweep", "--axis", "0.3", "3", "2.5", "--out", "x.csv"], "axis"),
    (["sweep", "--axis", "0.3", "3", "0", "--out", "x.csv"], "axis"),
    (["sweep", "--axis", "0.1", "inf", "2", "--out", "x.csv"], "axis"),
    (["sweep", "--axis", "0", "1", "100000", "--axis", "0", "1", "100000", "--out", "x.csv"],
     "axis"),
    (["sweep", "--axis", "-1", "1", "3", "--study", "code", "--out", "x.csv"], "q"),
    (["sweep", "--axis", "0.3", "3", "2", "--beta", "0", "--out", "x.csv"], "beta"),
    (["sweep", "--axis", "0.3", "3", "2", "--eps", "-1", "--out", "x.csv"], "eps"),
    (["sweep", "--axis", "0.3", "3", "2", "--out", "x.txt"], "out"),
    (["sweep", "--axis", "0.3", "3", "2", "--out", "/nonexistent-dir/x.csv"], "out"),
    (["sweep", "--axis", "1", "2", "2", "--forcing", "heaviside", "--n", "0", "--out", "x.csv"],
     "n"),
    (["sweep", "--axis", "1", "2", "2", "--axis", "1", "2", "2", "--forcing", "heaviside",
      "--modes", "0", "5", "--out", "x.csv"], "modes"),
    (["sweep", "--axis", "1", "2", "2", "--forcing", "heaviside", "--modes", "2", "4",
      "--out", "x.csv"], "modes"),
    (["sweep", "--axis", "0.3", "3", "2", "--workers", "0", "--out", "x.csv"], "n_workers"),
    (["sweep", "--axis", "0.3", "3", "2", "--n-ics", "0", "--out", "x.csv"], "n_ics"),
    (["sweep", "--axis", "0.3", "3", "2", "--seed", "-3", "--out", "x.csv"], "seed"),
    (["sweep"], "axis"),
    (["sweep", "--study", "code", "--axis", "0.5", "2", "2", "--resonance-tol", "0.5",
      "--out", "x.csv"], "resonance_tol"),
    (["sweep", "--study", "code", "--axis", "0.5", "2", "2", "--resonance-tol", "-1",
      "--out", "x.csv"], "resonance_tol"),
    (["basins", "--q", "0.3", "--out", "/proc/x.csv", "--no-progress"], "out"),
    (["info", "--q", "0.3", "--beta", "1e-320"], "beta"),
    (["info", "--masses", "1", "0.05", "--stiffnesses", "1", "0.79", "--beta", "1e-320"], "beta"),
    (["design", "--q", "0.7", "--beta", "1e-320"], "beta"),
    (["frobnicate"], "command"),
    ([], "command"),
]


def probe_cli(probes=CLI_PROBES):
    """Each bad command line: exit 2, exactly one stderr line naming the argument."""
    tried, clear, other = 0, 0, []
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            for argv, name in probes:
                err = io.StringIO()
                with redirect_stderr(err):
                    try:
                        code = cli_main(argv, out=io.StringIO())
                    except SystemExit as exc:
                        code = exc.code
                    except BaseException as exc:  # noqa: BLE001
                        code = f"raised {type(exc).__name__}"
                text = err.getvalue()
                tried += 1
                named = name in text or name.replace("_", "-") in text
                created = sorted(os.listdir("."))
                if code == 2 and text.count("\n") == 1 and named and not created:
                    clear += 1
                else:
                    other.append(f"saf {' '.join(argv)}: exit {code}, stderr {text!r}, "
                                 f"files {created}")
        finally:
            os.chdir(cwd)
    return tried, clear, other


# -- faults ---------------------------------------------------------------------------
CHILD = r"""
import dataclasses, sys, time
from concurrent.futures import ThreadPoolExecutor
import numpy as np
import saf_core as saf
from saf_core.studies.sweeps import sweep

@dataclasses.dataclass(frozen=True)
class Build:
    def __call__(self, p):
        return saf.Chain([1.0, p[0]], [1.0, 0.79], beta=0.02), saf.SignForcing(0.02)

@dataclasses.dataclass(frozen=True)
class SlowStudy:
    delay: float = 0.15
    def __call__(self, ch, forcing):
        time.sleep(self.delay)
        return {"code": saf.stability_code(ch, forcing), "w1": float(ch.omega[0]),
                "w2": float(ch.omega[1])}

executor = None if sys.argv[2] == "pool" else ThreadPoolExecutor(2)
sweep([(m,) for m in np.linspace(0.02, 0.5, int(sys.argv[3]))], Build(), SlowStudy(),
      executor=executor, n_workers=2, store=sys.argv[1], progress=False)
"""


def _child(store, mode="threads", n_points=12):
    return subprocess.Popen([sys.executable, "-c", CHILD, str(store), mode, str(n_points)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def fault_kill9(tmp: Path, kills=8, seed=1, n_points=12, suffix=".parquet"):
    """Kill -9 a sweep at random moments, resume each time; compare with a clean run."""
    rng = random.Random(seed)
    reference = tmp / f"reference{suffix}"
    proc = _child(reference, n_points=n_points)
    assert proc.wait(timeout=600) == 0, proc.stderr.read()
    store = tmp / f"killed{suffix}"
    injected = 0
    while True:
        proc = _child(store, n_points=n_points)
        if injected < kills:
            time.sleep(rng.uniform(0.5, 4.0))
            if proc.poll() is None:
                proc.kill()
                injected += 1
                proc.wait()
                continue
        if proc.wait(timeout=600) == 0:
            break
    identical = store.read_bytes() == reference.read_bytes()
    leftovers = [p.name for p in tmp.iterdir() if p.name.startswith(".killed")]
    return injected, injected if identical and not leftovers else 0


def _interruptible():
    """In the child before it starts: Ctrl-C as a shell gives it, whatever this process does
    with it (a child inherits an ignored SIGINT, and Python then installs no handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def fault_orphans(tmp: Path, failures: list | None = None):
    """SIGKILL / SIGTERM a sweep running on its own process pool: workers must go.

    ``failures`` (optional) receives one line per fault that was not survived."""
    import psutil

    failures = [] if failures is None else failures
    injected = survived = 0
    for sig in (signal.SIGKILL, signal.SIGTERM):
        store = tmp / f"pool-{int(sig)}.csv"
        proc = _child(store, mode="pool", n_points=40)
        deadline = time.time() + 120
        while time.time() < deadline and not (store.exists() and read_store(store).shape[0]):
            time.sleep(0.2)
        workers = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(sig)
        code = proc.wait(timeout=60)
        gone, alive = psutil.wait_procs(workers, timeout=10)
        injected += 1
        kept = read_store(store).shape[0] >= 1
        expected_code = -9 if sig == signal.SIGKILL else 128 + int(sig)
        if not alive and kept and code == expected_code:
            survived += 1
        else:
            failures.append(f"{sig!r}: exit {code} (wanted {expected_code}), {len(alive)} of "
                            f"{len(workers)} workers alive, rows kept: {kept}")
        for p in alive:
            p.kill()
    # Ctrl-C on the command line: one line, exit 130, workers gone, finished rows kept.  The
    # sweep must still be running when the first row lands, whatever the machine's load:
    # 8 points of 24 runs could finish within a second of it (a signal at exit tests
    # nothing), these 200 points of 200 runs take 8 s with every design cached (41 s without).
    store = tmp / "cli-int.csv"
    proc = subprocess.Popen([sys.executable, "-m", "saf_core", "sweep", "--axis", "0.3", "3", "200",
                             "--study", "basins", "--n-ics", "200", "--workers", "2",
                             "--no-progress", "--out", str(store)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_interruptible)
    deadline = time.time() + 300
    while time.time() < deadline and not (store.exists() and read_store(store).shape[0]):
        time.sleep(0.2)
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=60)
    err = proc.stderr.read()
    gone, alive = psutil.wait_procs(workers, timeout=10)
    injected += 1
    if code == 130 and err.count("\n") == 1 and "interrupted" in err and not alive \
            and read_store(store).shape[0] >= 1:
        survived += 1
    else:
        failures.append(f"Ctrl-C: exit {code}, {len(alive)} of {len(workers)} workers alive, "
                        f"stderr {err!r}, Ctrl-C in this process: "
                        f"{signal.getsignal(signal.SIGINT)!r}")
    for p in alive:
        p.kill()
    return injected, survived


def fault_truncate(tmp: Path):
    """Every cut of a CSV store, and byte flips of a Parquet store."""
    from concurrent.futures import ThreadPoolExecutor

    from saf_core import StoreError

    injected = survived = 0
    for suffix in (".csv", ".parquet"):
        store = tmp / f"good{suffix}"
        with ThreadPoolExecutor(1) as pool:
            sweep([(0.3,), (1.0,), (3.0,)], ChainFromQ(), CodeStudy(), executor=pool,
                  store=store, progress=False)
        good = store.read_bytes()
        frame = read_store(store)
        damaged = tmp / f"damaged{suffix}"
        if suffix == ".csv":
            variants = [good[:k] for k in range(1, len(good))]
        else:
            rng = random.Random(0)
            variants = []
            for _ in range(300):
                k = rng.randrange(len(good))
                variants.append(good[:k] + bytes([good[k] ^ (1 << rng.randrange(8))]) + good[k + 1:])
            variants += [good[: len(good) // 2], good[:-1]]
        for data in variants:
            damaged.write_bytes(data)
            injected += 1
            try:
                back = read_store(damaged)
            except StoreError as exc:
                survived += str(damaged) in str(exc)
                continue
            except Exception:  # noqa: BLE001
                continue
            survived += back.equals(frame)
    return injected, survived


def fault_concurrent(tmp: Path):
    """A second writer on a store in use is refused at once; the first loses nothing."""
    from saf_core import StoreError

    store = tmp / "shared.csv"
    proc = _child(store, n_points=12)
    deadline = time.time() + 120
    lock = tmp / ".shared.csv.lock"
    while time.time() < deadline and not lock.exists():
        time.sleep(0.05)
    start = time.time()
    refused = False
    try:
        sweep([(0.3,)], ChainFromQ(), CodeStudy(), store=store, progress=False)
    except StoreError as exc:
        refused = "another" in str(exc) and time.time() - start < 5
    ok = proc.wait(timeout=600) == 0 and read_store(store).shape[0] == 12
    return 1, int(refused and ok)


def fault_settings(tmp: Path):
    """A store made with other settings is refused naming the setting."""
    from concurrent.futures import ThreadPoolExecutor

    from saf_core import StoreError

    store = tmp / "settings.csv"
    with ThreadPoolExecutor(1) as pool:
        sweep([(0.3,)], ChainFromQ(beta=0.02), CodeStudy(), executor=pool, store=store,
              progress=False)
    try:
        sweep([(0.3,)], ChainFromQ(beta=0.05), CodeStudy(), store=store, progress=False)
    except StoreError as exc:
        return 1, int("build.beta" in str(exc))
    return 1, 0


def main(quick: bool = False) -> dict:
    t0 = time.time()
    api = probe_api(POOL[::3] if quick else POOL)
    cli = probe_cli()
    tried = api[0] + cli[0]
    clear = api[1] + cli[1]
    others = api[2] + cli[2]
    ok_results = tried - clear - len(others)
    worst = [line for line in others if severity(line.rsplit("): ", 1)[-1]) == "worst"
             or line.startswith("saf ") and "exit 0" in line]
    print(f"inputs: {tried} probes tried, {clear} clear errors, {ok_results} finite results, "
          f"{len(others)} other ({len(others) - len(worst)} bad, {len(worst)} worst)")
    for line in others:
        print("   worst:" if line in worst else "   bad:  ", line)
    faults = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        faults["truncate/flip"] = fault_truncate(tmp)
        faults["settings"] = fault_settings(tmp)
        if not quick:
            faults["kill -9 + resume, Parquet"] = fault_kill9(tmp)
            faults["kill -9 + resume, CSV"] = fault_kill9(tmp, seed=2, suffix=".csv")
            faults["concurrent writer"] = fault_concurrent(tmp)
            faults["SIGKILL/SIGTERM pool"] = fault_orphans(tmp)
    injected = sum(v[0] for v in faults.values())
    survived = sum(v[1] for v in faults.values())
    for key, (a, b) in faults.items():
        print(f"   fault {key}: {a} injected, {b} survived")
    print(f"faults: {injected} injected, {survived} survived ({time.time() - t0:.0f} s)")
    return {"tried": tried, "clear": clear, "finite": ok_results, "other": others,
            "worst": worst, "injected": injected, "survived": survived}


if __name__ == "__main__":
    main(quick="--quick" in sys.argv[1:])
