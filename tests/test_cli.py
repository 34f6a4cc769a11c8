"""Command line: output agrees with the library, bad arguments exit 2 with one line."""
from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest

import saf_core as saf
from saf_core import cli
from saf_core.cli import main
from saf_core import read_store


def run(argv):
    out = io.StringIO()
    code = main(argv, out=out)
    return code, out.getvalue()


def test_info_reports_modal_data_q_axial_points_and_code():
    code, text = run(["info", "--masses", "1", "0.05", "--stiffnesses", "1", "0.79",
                      "--beta", "0.02", "--forcing", "sign", "--eps", "0.02"])
    ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    forcing = saf.SignForcing(0.02)
    assert code == 0
    assert f"{ch.q[0]:.6g}" in text
    for w in ch.omega:
        assert f"{w:.6g}" in text
    for A in saf.axial_amplitudes(ch, forcing):
        assert f"{A:.6g}" in text
    assert f"stability code: {saf.stability_code(ch, forcing)}" in text


def test_info_heaviside_with_designed_chain():
    code, text = run(["info", "--q-tilde", "-", "1.55", "-", "1.55", "--eps", "0.05"])
    assert code == 0 and "q~ (Table 3):" in text and "1.55" in text
    assert "stability code:" in text


def test_design_prints_a_chain_that_realises_q():
    code, text = run(["design", "--q", "1.067", "0.422", "--beta", "0.02"])
    assert code == 0
    masses = [float(v) for v in text.split("masses:")[1].splitlines()[0].split()]
    stiff = [float(v) for v in text.split("stiffnesses:")[1].splitlines()[0].split()]
    ch = saf.Chain(masses=masses, stiffnesses=stiff, beta=0.02)
    np.testing.assert_allclose(ch.q, [1.067, 0.422], rtol=1e-8)
    assert "stability code (sign): SSU" in text


def test_basins_table(tmp_path):
    out_file = tmp_path / "ics.csv"
    code, text = run(["basins", "--q", "0.3", "--n-ics", "10", "--no-progress",
                      "--out", str(out_file)])
    assert code == 0 and "stability code SU" in text
    row = [line.split() for line in text.splitlines() if line.strip().startswith("1 ")]
    assert row and row[0][1] == "10"                          # all ten in mode 1
    assert read_store(out_file).shape[0] == 10


def test_sweep_writes_store(tmp_path):
    store = tmp_path / "results.csv"
    code, text = run(["sweep", "--axis", "0.3", "3.0", "2", "--study", "code",
                      "--workers", "1", "--out", str(store), "--no-progress"])
    assert code == 0
    assert read_store(store)["code"].tolist() == ["SU", "US"]


@pytest.mark.parametrize("argv, match", [
    (["info", "--masses", "1", "-0.05", "--stiffnesses", "1", "0.79"], "`masses`"),
    (["info", "--masses", "1", "0.05"], "`stiffnesses`"),
    (["info", "--q", "0.3", "--masses", "1", "1", "--stiffnesses", "1", "1"], "exactly one"),
    (["design", "--q", "-1"], "`q`"),
    (["basins", "--q", "0.3", "--n-ics", "0", "--no-progress"], "`n_ics`"),
    (["sweep", "--axis", "0.3", "3", "2.5", "--out", "x.csv"], "`axis`"),
    (["sweep", "--axis", "0.3", "3", "2", "--out", "x.txt", "--study", "code"], "`out`"),
])
def test_library_errors_exit_2_with_one_line(argv, match, capsys):
    assert main(argv, out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and err.startswith(f"saf {argv[0]}: error:")


def test_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["info", "--beta", "abc"])
    assert exc.value.code == 2
    assert "invalid float value" in capsys.readouterr().err


def test_module_and_console_script_entry_points():
    proc = subprocess.run([sys.executable, "-m", "saf_core", "info", "--q", "0.3"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "stability code: SU" in proc.stdout
    bad = subprocess.run([sys.executable, "-m", "saf_core", "info", "--masses", "1", "-1",
                          "--stiffnesses", "1", "1"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and bad.stdout == ""
    script = shutil.which("saf", path=os.path.dirname(sys.executable))
    if script is None:
        pytest.skip("console script `saf` not installed in this environment")
    proc = subprocess.run([script, "info", "--q", "3.0"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and "stability code: US" in proc.stdout


def test_resonance_tolerance_reaches_the_designer():
    code, text = run(["design", "--q", "1.711", "3", "--resonance-tol", "0.2", "--screen", "off"])
    assert code == 0
    masses = [float(v) for v in text.split("masses:")[1].splitlines()[0].split()]
    stiff = [float(v) for v in text.split("stiffnesses:")[1].splitlines()[0].split()]
    w = saf.Chain(masses=masses, stiffnesses=stiff, beta=0.02).omega
    ratios = np.concatenate([w[1:] / w[:-1], w[2:] / w[:-2]])
    odd = 2 * np.floor((ratios - 1) / 2 + 0.5) + 1
    assert np.all(np.abs(ratios / odd - 1) >= 0.2 - 1e-9)
    assert main(["design", "--q", "3", "3", "--resonance-tol", "-1"], out=io.StringIO()) == 2


def test_screen_reaches_the_designer(capsys):
    # 20 % from odd integers leaves modes 2-3 at 3:2, inside its locking width: the
    # default warns and keeps the chain, "require" refuses it, "off" is silent
    argv = ["design", "--q", "1.711", "3", "--resonance-tol", "0.2"]
    with pytest.warns(saf.AveragingValidityWarning, match="modes 2-3 at 3:2"):
        code, screened = run(argv)
    assert code == 0
    assert main([*argv, "--screen", "require"], out=io.StringIO()) == 2
    assert "inside a locking width (modes 2-3 at 3:2" in capsys.readouterr().err
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code, text = run([*argv, "--screen", "off"])
    assert code == 0 and text == screened
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--screen", "maybe"], out=io.StringIO())
    assert exc.value.code == 2 and "--screen: invalid choice" in capsys.readouterr().err
    assert cli.SCREEN_MODES == saf.design.search.SCREEN_MODES
