"""A newcomer's first run: the package as a wheel, installed outside the checkout, flies its
demo from any directory; example configs copy out; training without the `rl` extra says what
to install, with no traceback."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from gasswarm.bridge.mission import AT_SOURCE

# fixed ports (SITL's 5760 + 10 i and 14540 + i; the demo's mock on the same): one at a time,
# on one pytest-xdist worker (`make test` runs two)
pytestmark = pytest.mark.xdist_group("fixed_ports")

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.timeout(300)
def test_the_wheel_flies_the_demo_outside_the_checkout(tmp_path):
    dist = tmp_path / "dist"
    # built from a copy: setuptools leaves build/ in the tree it builds
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis"))
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                            "-w", str(dist), str(src)], capture_output=True, text=True, timeout=240)
    assert built.returncode == 0, built.stderr
    (wheel,) = dist.glob("gasswarm-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    site = Path(subprocess.run([str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # the dependencies from this environment, by a plain path entry: its site directory's .pth
    # files (the checkout's editable install among them) are not run, so gasswarm itself comes
    # from the wheel alone
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
                   check=True, timeout=120)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    py = str(venv / "bin" / "python")
    where = subprocess.run([py, "-c", "import gasswarm; print(gasswarm.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert where.startswith(str(site)), where
    out = subprocess.run([py, "-m", "gasswarm", "demo", "--json", "--no-live", "--out", str(work / "runs")], cwd=work,
                         env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["scenario"] == "demo"
    # every vehicle flew its seek to an end and landed; which finds the source is the demo's own
    # test (hil_tests/test_swarm_e2e.py, at 5x): at the demo's 10x, the first seconds of a loaded
    # CI run (Ray's head starting beside it) left the finder no_progress 4.6 m out
    for v in summary["vehicles"]:
        assert v["error"] is None and v["landed"] and v["outcome"] in (*AT_SOURCE, "no_progress"), v
    assert Path(summary["plot"]).is_file()
    copied = subprocess.run([py, "-m", "gasswarm", "examples", "can_demo", "--to", str(work / "mine")], cwd=work,
                            env=env, capture_output=True, text=True, timeout=60)
    assert copied.returncode == 0, copied.stderr
    assert sorted(p.name for p in (work / "mine").iterdir()) == ["can_demo.yaml", "gas_sensor_array.dbc"]


@pytest.mark.parametrize("argv", [["train", "configs/train_shielded.yaml"], ["experiment", "rl-noise", "--episodes", "10"]])
def test_without_the_rl_extra_training_names_the_extra_to_install(argv):
    code = ("import sys\n"
            "for m in ('torch', 'gymnasium', 'pettingzoo'): sys.modules[m] = None  # not installed\n"
            "from gasswarm.cli import main\n"
            f"sys.exit(main({argv!r}))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert "needs the 'rl' extra" in out.stderr and "pip install 'gasswarm[rl]'" in out.stderr
    assert "Traceback" not in out.stderr
