"""Exact orbits as tools: grazing flagged on a branch, exact stability maps, `saf orbit`."""
import io

import numpy as np
import pytest

import saf_core as saf
from saf_core.cli import main

SIGN = saf.SignForcing(0.02)
#: omega2/omega1 = 2.995, q = 2.91: the third harmonic of the mode-1 cycle drives mode 2
RESONANT = dict(masses=[1, 0.03], stiffnesses=[1, 0.2517])
THREE = saf.Chain([1.0, 2.1209271638258964, 0.11968222857311243],
                  [1.0, 1.361685745523224, 0.29716585256607686], beta=0.02)


def test_grazing_is_flagged_not_stepped_across():
    """Lowering beta strengthens the resonant third harmonic until the tip velocity
    touches zero inside the half period: the branch reports the grazing point (located
    to 1e-8) and stops there, because no admissible mode-1 cycle lies beyond it."""
    ch = saf.Chain(beta=0.005, **RESONANT)
    branch = saf.continue_orbit(ch, SIGN, 1, parameter="beta", to=0.002, n_points=20)
    assert len(branch.events) == 1 and "grazing at beta = 0.00494" in branch.events[0]
    assert branch.stopped.startswith("no orbit beyond the grazing point")
    assert branch.orbits[-1].grazing_margin < 1e-5 < branch.orbits[0].grazing_margin
    assert all(o.n_switches == 2 for o in branch.orbits)
    with pytest.raises(saf.NoOrbitError, match="changes sign"):
        saf.periodic_orbit(saf.Chain(beta=0.003, **RESONANT), SIGN, 1)


def test_exact_map_of_given_chains():
    m = saf.exact_stability_map([1.067, 1.2], [0.422], chains=[[THREE, None]])
    cell = m.at(1.067, 0.422)
    assert cell["code"] == "SSN" and cell["averaged"] == "SSU"
    assert cell["switches1"] == 2 and np.isnan(cell["mu3"]) and cell["mu1"] < 1
    assert m.at(1.2, 0.422)["code"] == "" and m.at(1.2, 0.422)["error"] == "no chain"
    frame = m.to_frame()
    assert frame["code"].tolist() == ["SSN", ""]
    with pytest.raises(ValueError, match="chains"):
        saf.exact_stability_map([1.0, 2.0], [0.5], chains=[[THREE]])
    with pytest.raises(TypeError, match="chains"):
        saf.exact_stability_map([1.0], [0.5], chains=[["chain"]])
    with pytest.raises(ValueError, match="plane"):
        saf.exact_stability_map([1.0], [0.5], plane="q")


def test_exact_map_designs_its_chains():
    m = saf.exact_stability_map([0.75], [0.55], design={"screen": "off"})
    cell = m.at(0.75, 0.55)
    assert cell["averaged"] == "SSS" and len(cell["code"]) == 3 and cell["error"] == ""


def run(argv):
    out = io.StringIO()
    return main(argv, out=out), out.getvalue()


def test_cli_orbit_table():
    code, text = run(["orbit", "--masses", *map(str, THREE.masses), "--stiffnesses",
                      *map(str, THREE.stiffnesses), "--beta", "0.02"])
    assert code == 0
    orbit = saf.periodic_orbit(THREE, SIGN, 1)
    assert f"{orbit.max_multiplier:.6g}" in text and f"{orbit.period:.6g}" in text
    assert "exact stability code: SSN (averaged, Tables 1-3: SSU" in text
    assert "mode 3: v_n(z0(h)) has no root" in text


@pytest.mark.parametrize("argv, match", [
    (["orbit", "--masses", "1", "0.05", "--stiffnesses", "1", "0.79", "--eps", "-1"], "eps"),
    (["orbit", "--masses", "1", "0.05", "--stiffnesses", "1", "0.79", "--forcing",
      "heaviside", "--x0", "0"], "x0 = 0"),
    (["orbit", "--masses", "1", "0.05"], "stiffnesses"),
])
def test_cli_orbit_bad_arguments_exit_2_with_one_line(argv, match, capsys):
    out = io.StringIO()
    assert main(argv, out=out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and err.startswith("saf orbit: error")
    assert out.getvalue() == ""


def test_exact_map_heaviside_plane():
    """A cell of the Heaviside map's plane (4 DOF, q~1, q~3 < 1): modes 1 and 3 have no
    cycle at all (N), where Table 3's code says U."""
    ch = saf.Chain([1.0, 5.91668854802749, 0.5181114276130525, 0.0801072588332029],
                   [6.2692263358673115, 10.841046391300095, 2.32074561670483,
                    1.5029864410481144], beta=0.02)
    m = saf.exact_stability_map([1.35], [1.1166666666666667], plane="heaviside", eps=0.05,
                                x0=0.03, chains=[[ch]])
    cell = m.at(1.35, 1.1166666666666667)
    assert m.names == ("q_tilde2", "q_tilde4")
    assert cell["code"] == "NSNS" and cell["averaged"] == "USUS"
    assert cell["switches2"] == cell["switches4"] == 2


def test_threshold_by_continuation_matches_the_bracketed_one():
    """``exact_threshold(..., to=)`` continues the branch and locates its first change;
    it agrees with Brent's method on a bracket to the 1e-8 both promise."""
    ch = saf.Chain([1.0, 0.05685232], [1.0, 0.28612391], beta=0.03)      # q = 2.0247
    along = saf.exact_threshold(ch, SIGN, 1, parameter="beta", to=0.01)
    bracketed = saf.exact_threshold(ch, SIGN, 1, parameter="beta", bracket=(0.015, 0.025))
    assert abs(along.value - bracketed.value) < 2e-8
    assert along.kind == "complex pair" and not along.stable_below
    with pytest.raises(ValueError, match="keeps its stability"):
        saf.exact_threshold(ch, SIGN, 2, parameter="beta", to=0.025)


def test_branch_through_the_heaviside_designer():
    """``q_tilde<k>`` parameters re-design the chain at every point; the mode-1 cycle's
    ratios follow (checked on the designed chains)."""
    design = {"screen": "off"}
    ch = saf.design_for_q_tilde([1.5, 1.2], eps=0.05, beta=0.02, **design)
    forcing = saf.HeavisideForcing(0.05, 0.03)
    branch = saf.continue_orbit(ch, forcing, 1, parameter="q_tilde2", to=1.3, n_points=1,
                                design=design)
    assert branch.values.tolist() == [1.2, 1.3] and not branch.stopped
    end = branch.orbits[-1].chain
    assert np.allclose(end.q_tilde(0.05), [1.5, 1.3], rtol=1e-9)
    with pytest.raises(ValueError, match="free entry|q_tilde"):
        saf.continue_orbit(ch, forcing, 1, parameter="q_tilde3", to=1.3)


def _blas_threads():
    from threadpoolctl import threadpool_info

    return sorted({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})


@pytest.mark.parametrize("call", [
    lambda: saf.periodic_orbit(THREE, SIGN, 1),
    lambda: saf.exact_stability_code(THREE, SIGN),
    lambda: saf.exact_stability_map([1.067], [0.422], chains=[[THREE]]),
    lambda: saf.continue_orbit(saf.Chain([1.0, 0.05685232], [1.0, 0.28612391], beta=0.03),
                               SIGN, 1, parameter="beta", to=0.029, n_points=2),
], ids=["periodic_orbit", "exact_stability_code", "exact_stability_map", "continue_orbit"])
def test_orbit_code_runs_on_one_blas_thread(call, monkeypatch):
    """Inside the orbit code every BLAS library is limited to one thread, whatever the
    caller set (a spy on the segment flow records the limit), and the caller's limit
    is back afterwards."""
    from threadpoolctl import threadpool_limits
    from saf_core.orbits.flow import Flow

    seen = []
    expm = Flow.expm

    def spy(self, r, t):
        seen.append(tuple(_blas_threads()))
        return expm(self, r, t)

    monkeypatch.setattr(Flow, "expm", spy)
    with threadpool_limits(2, user_api="blas"):
        call()
        assert _blas_threads() == [2]
    assert seen and set(seen) == {(1,)}

