"""`make test` checks its Debian packages first (tools/system_deps.sh): present ones pass,
missing ones without root stop at once with the command to run."""
from __future__ import annotations

import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "tools" / "system_deps.sh"


def run(tmp_path, *packages, uid="1000"):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    (bin_dir / "id").write_text(f"#!/bin/sh\necho {uid}\n")
    (bin_dir / "present-tool").write_text("#!/bin/sh\n")
    for f in bin_dir.iterdir():
        f.chmod(0o755)
    return subprocess.run(["/bin/sh", str(SCRIPT), *packages], env={"PATH": str(bin_dir)},
                          capture_output=True, text=True, timeout=20)


def test_present_packages_pass(tmp_path):
    proc = run(tmp_path, "present-tool")
    assert proc.returncode == 0 and proc.stderr == ""


def test_missing_package_without_root_prints_the_command(tmp_path):
    proc = run(tmp_path, "chromium", "present-tool")
    assert proc.returncode == 1
    assert "sudo apt-get install -y chromium" in proc.stderr
    assert "present-tool" not in proc.stderr


def test_missing_package_as_root_without_apt_fails_clearly(tmp_path):
    proc = run(tmp_path, "chromium", uid="0")   # root, but no apt-get on this PATH
    assert proc.returncode == 1 and "apt-get install -y chromium" in proc.stderr
