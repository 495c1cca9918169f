"""Training runs and policy evaluations as executor tasks that work on any machine of a
cluster: a run is trained in a scratch directory where its task runs and comes back as an
archive, unpacked into the experiment's own directory here; a policy goes out as its file's
bytes. So no node needs the driver's file system."""

from __future__ import annotations

import io
import json
import tarfile
import tempfile
from pathlib import Path

from gasswarm.experiments.evaluate import Evaluation, evaluate
from gasswarm.rl.run import TrainArgs, new_run_dir
from gasswarm.rl.train import train
from gasswarm.rl.world import WorldConfig


def train_task(args: TrainArgs) -> tuple[dict, bytes]:
    """Train `args` quietly (its out_dir is ignored): (its summary, its run directory as a tar.gz)."""
    with tempfile.TemporaryDirectory(prefix="gasswarm-train-") as scratch:
        summary = train(args.model_copy(update={"out_dir": scratch}), progress=False, log=lambda *a: None)
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w:gz") as tar:
            tar.add(summary["run_dir"], arcname=Path(summary["run_dir"]).name)
    return summary, buf.getvalue()


def unpack_run(summary: dict, archive: bytes, parent: Path) -> dict:
    """A train_task's run unpacked under `parent` (a name of its own there: -2, -3 for a
    clash); its summary with the paths of here."""
    remote = Path(summary["run_dir"])
    _, run_dir = new_run_dir(parent, remote.name)
    with tarfile.open(fileobj=io.BytesIO(archive), mode="r:gz") as tar, tempfile.TemporaryDirectory(dir=parent) as tmp:
        members = tar.getmembers()
        if any(m.name != remote.name and not m.name.startswith(remote.name + "/") or ".." in Path(m.name).parts
               or not (m.isfile() or m.isdir()) for m in members):
            raise ValueError(f"the archive of {remote.name} holds more than its run directory")
        safe = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}  # Python >= 3.10.12 has it
        tar.extractall(tmp, members=members, **safe)
        for item in (Path(tmp) / remote.name).iterdir():
            item.rename(run_dir / item.name)
    local = summary | {"run_dir": str(run_dir), "policy": str(run_dir / Path(summary["policy"]).relative_to(remote))}
    # the files name the run's directory here, not the scratch one it was trained in
    (run_dir / "summary.json").write_text(json.dumps(local, indent=2))
    config = json.loads((run_dir / "config.json").read_text()) | {"out_dir": str(parent)}
    (run_dir / "config.json").write_text(json.dumps(config, indent=2))
    return local


def evaluate_task(controller: str | bytes, world: WorldConfig, episodes: int, keep_trajectories: int = 0,
                  seed: int = 0, sample: bool = True) -> Evaluation:
    """evaluate() on the held-out maps of `seed`: controller a policy given as its .npz file's
    bytes, or a spec evaluate() takes that needs no file here ('policy', a registered kind)."""
    if isinstance(controller, str):
        return evaluate(controller, world, episodes=episodes, seed=seed, keep_trajectories=keep_trajectories,
                        sample=sample)
    with tempfile.TemporaryDirectory(prefix="gasswarm-eval-") as scratch:
        path = Path(scratch) / "policy.npz"
        path.write_bytes(controller)
        return evaluate(f"policy:{path}", world, episodes=episodes, seed=seed, keep_trajectories=keep_trajectories,
                        sample=sample)
