"""The layer order in .importlinter holds, and an upward import breaks it (make test runs
lint-imports first; this is the same check, and proof that it can fail)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def lint(tree: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(tree)}  # this tree's gasswarm, not the installed one
    return subprocess.run([str(LINT), "--config", str(tree / ".importlinter"), "--no-cache"], cwd=tree, env=env,
                          capture_output=True, text=True, timeout=120)


def test_the_package_keeps_its_layers():
    out = lint(ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_an_upward_import_breaks_the_contract(tmp_path):
    shutil.copytree(ROOT / "gasswarm", tmp_path / "gasswarm", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / ".importlinter", tmp_path / ".importlinter")
    clock = tmp_path / "gasswarm" / "core" / "clock.py"
    clock.write_text(clock.read_text() + "\nfrom gasswarm.bridge import runner  # noqa: E402, F401\n")
    out = lint(tmp_path)
    assert out.returncode != 0 and "BROKEN" in out.stdout
    assert "gasswarm.core.clock -> gasswarm.bridge.runner" in out.stdout
