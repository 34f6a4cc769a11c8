"""Every public entry point validates (issue 10, part 3): the items seen by a hostile
user, each with the message naming the argument, and a property test over all entry
points with arbitrary bad values."""
from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import saf_core as saf
from saf_core.cli import build_parser, main
from saf_core import ChainFromQ, CodeStudy, sweep

import probe_inputs  # tests/probe_inputs.py, beside reference_averages.py

CH = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
SIGN = saf.SignForcing(0.02)
SF = saf.SlowFlow(CH, SIGN)


@pytest.mark.parametrize("call, match", [
    (lambda: saf.Chain([1e308, 1], [1, 1], beta=0.02), "`masses`"),
    (lambda: saf.Chain([1e-308, 1], [1, 1], beta=0.02), "`masses`"),
    (lambda: saf.Chain([1, 1], [1e-300, 1], beta=0.02), "`stiffnesses`"),
    (lambda: saf.Chain([1, 0.05], [1, 0.79], beta=1e308), "`beta`"),
    (lambda: saf.Chain([1e-300, 1], [1, 1], beta=0.02), "`masses`"),
    (lambda: saf.Chain([1 + 1j, 1], [1, 1], beta=0.02), "`masses` must be real"),
    (lambda: saf.find_critical_points(SF, tol=-1), "`tol`"),
    (lambda: saf.find_critical_points(SF, tol=np.nan), "`tol`"),
    (lambda: saf.find_critical_points(SF, seed="a"), "`seed`"),
    (lambda: saf.find_critical_points(SF, seed=-1), "`seed`"),
    (lambda: saf.find_critical_points(SF, seed=1.5), "`seed`"),
    (lambda: saf.find_critical_points(SF, n_starts=1.5), "`n_starts`"),
    (lambda: SF.integrate([0.1, 0.1], (0, 10), t_eval=[np.nan]), "`t_eval`"),
    (lambda: SF.integrate([0.1, 0.1], (0, 10), t_eval=[20.0]), "`t_eval`"),
    (lambda: SF.integrate([0.1, 0.1], (0, 10), rtol=-1), "`rtol`"),
    (lambda: SF.jacobian([0.1, 0.1], tol=0), "`tol`"),
    (lambda: saf.modal_amplitudes(None, CH), "`res`"),
    (lambda: saf.modal_amplitudes((np.zeros(3), np.zeros(3)), CH), "`res`"),
    (lambda: saf.modal_amplitudes((np.full(2, np.nan), np.zeros(2)), CH), "`res`"),
    (lambda: saf.modal_amplitudes((np.zeros(2), np.zeros(2)), "chain"), "`chain`"),
    (lambda: saf.mixed_points(CH, SIGN, modes=(1.5, 2)), "`modes`"),
    (lambda: saf.BasinSettings(n_ics=2, settle="no"), "`settle`"),
    (lambda: saf.BasinSettings(n_ics=0), "`n_ics`"),
    (lambda: saf.design_for_q([0.7], beta=0.02, harmonics="even"), "`harmonics`"),
    (lambda: saf.simulate(CH, SIGN, [0, 0], [0.01, 0], (0, 1), max_switches=10**20),
     "`max_switches`"),
    (lambda: saf.design_for_q([0.7], beta=1e308), "`beta`"),
    (lambda: sweep("abc", ChainFromQ(), CodeStudy(), store=None, progress=False), "`points`"),
    (lambda: sweep([(0.3,)], ChainFromQ(), CodeStudy(), store=123, progress=False), "`store`"),
    (lambda: saf.stability_map_q_tilde([1.5], [1.5], q_tilde_other=None), "`q_tilde_other`"),
])
def test_seen_bad_inputs_give_a_clear_error(call, match):
    with pytest.raises((ValueError, TypeError), match=match):
        call()


def test_diverging_slow_flow_reports_instead_of_raising():
    ch = saf.design_for_q_tilde([None, 2.5], eps=0.05, beta=0.02)
    sf = saf.SlowFlow(ch, saf.HeavisideForcing(0.05, 0.03))
    traj = sf.integrate([0.01, 0.01], (0, 1e6))
    assert not traj.success and "diverged" in traj.message
    assert np.all(np.isfinite(traj.A)) and traj.t[-1] < 1e6


def test_design_accepts_its_targets_by_keyword():
    assert saf.design_for_q(q=[0.7], beta=0.02).q[0] == 0.7


@pytest.mark.parametrize("argv, name", [(argv, name) for argv, name in probe_inputs.CLI_PROBES])
def test_cli_bad_arguments_one_line_exit_2_no_files(argv, name):
    tried, clear, other = probe_inputs.probe_cli([(argv, name)])
    assert clear == tried == 1, other


def test_cli_info_refuses_non_finite_modal_data(capsys):
    code = main(["info", "--masses", "1e308", "1", "--stiffnesses", "1", "1"], out=io.StringIO())
    assert code == 2 and "inf" not in capsys.readouterr().out


def test_every_cli_option_has_help_and_design_lists_only_its_own():
    parser = build_parser()
    subparsers = next(a for a in parser._actions if a.choices and "info" in a.choices).choices
    for name, sub in subparsers.items():
        for action in sub._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"saf {name} {action.option_strings} has no help"
    design = subparsers["design"].format_help()
    assert "--masses" not in design and "--forcing" not in design and "--q-tilde" in design


def test_design_prints_nothing_before_a_bad_eps(capsys):
    out = io.StringIO()
    assert main(["design", "--q-tilde", "1.5", "--eps", "0"], out=out) == 2
    assert out.getvalue() == "" and "`eps`" in capsys.readouterr().err


def test_basins_out_holds_the_initial_conditions(tmp_path):
    path = tmp_path / "ics.csv"
    assert main(["basins", "--q", "0.3", "--n-ics", "4", "--no-progress", "--out", str(path)],
                out=io.StringIO()) == 0
    frame = saf.read_store(path)
    ics = saf.sample_initial_conditions(saf.design_for_q([0.3], beta=0.02), SIGN, n=4, seed=0)
    np.testing.assert_array_equal(frame[["x0_1", "x0_2"]].to_numpy(), ics.x)
    np.testing.assert_array_equal(frame[["v0_1", "v0_2"]].to_numpy(), ics.v)
    assert {"label", "A1", "theta0_1", "A0_1"} <= set(frame.columns)


ENTRY_POINTS = probe_inputs.entry_points()
BAD = st.one_of(st.sampled_from(probe_inputs.POOL), st.floats(), st.text(max_size=3),
                st.integers(min_value=-2**70, max_value=2**70), st.complex_numbers(),
                st.lists(st.floats(), max_size=3), st.none(), st.booleans())


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(label=st.sampled_from(sorted(ENTRY_POINTS)), data=st.data())
def test_property_bad_values_give_a_named_error_or_a_finite_result(label, data):
    fn, valid = ENTRY_POINTS[label]
    arg = data.draw(st.sampled_from(sorted(valid)), label="argument")
    bad = data.draw(BAD, label="value")
    verdict = probe_inputs.classify_call(fn, dict(valid, **{arg: bad}), arg)
    assert verdict in ("clear", "ok"), f"{label}({arg}={bad!r}): {verdict}"
