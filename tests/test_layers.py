"""The layer order in .importlinter holds, and an upward import breaks it (make test runs
lint-imports first; this is the same check, and proof that it can fail)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def lint(tree: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(tree)}  # this tree's gasswarm, not the installed one
    return subprocess.run([str(LINT), "--config", str(tree / ".importlinter"), "--no-cache"], cwd=tree, env=env,
                          capture_output=True, text=True, timeout=120)


def test_the_package_keeps_its_layers():
    out = lint(ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.parametrize("module, imported", [
    ("core/clock.py", "gasswarm.bridge.runner"),
    ("config/scenario.py", "gasswarm.bridge.runner"),  # the validated models sit below the bridge
    ("fields/plumes.py", "gasswarm.controllers.vector_sum"),
    ("controllers/vector_sum.py", "gasswarm.rl.world"),  # the flight controllers sit below the RL world
    ("autopilots/dynamics.py", "gasswarm.batchsim.simulator"),
])
def test_an_upward_import_breaks_the_contract(tmp_path, module, imported):
    shutil.copytree(ROOT / "gasswarm", tmp_path / "gasswarm", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / ".importlinter", tmp_path / ".importlinter")
    path = tmp_path / "gasswarm" / module
    path.write_text(path.read_text() + f"\nimport {imported}  # noqa: E402, F401\n")
    out = lint(tmp_path)
    assert out.returncode != 0 and "BROKEN" in out.stdout
    importer = "gasswarm." + module.removesuffix(".py").replace("/", ".")
    assert f"{importer} -> {imported}" in out.stdout


@pytest.mark.parametrize("module", ["controllers/policy.py", "bridge/runner.py", "batchsim/simulator.py"])
def test_torch_outside_the_rl_package_breaks_the_contract(tmp_path, module):
    """Flying, the CLI's help and `import gasswarm` need no torch: only gasswarm.rl may import it."""
    shutil.copytree(ROOT / "gasswarm", tmp_path / "gasswarm", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / ".importlinter", tmp_path / ".importlinter")
    path = tmp_path / "gasswarm" / module
    path.write_text(path.read_text() + "\n\ndef _f():\n    import torch  # noqa: F401\n")
    out = lint(tmp_path)
    importer = "gasswarm." + module.removesuffix(".py").replace("/", ".")
    assert out.returncode != 0 and "is not allowed to import torch" in out.stdout
    assert f"{importer} -> torch" in out.stdout
