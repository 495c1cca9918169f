"""Training speed at the paper's budget: 10,000 REINFORCE episodes (configs/train_paper.yaml) on
this machine (target <= 30 s), beside the same trainer stepping one episode at a time
(batch_episodes = 1) for a sample of episodes, measured in the same run.

Run: `python bench/train_speed.py [--sample 300]`.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from gasswarm.config import load_model
from gasswarm.rl.train import TrainArgs, train

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sample", type=int, default=300, help="episodes for the one-at-a-time reference")
    args = p.parse_args()
    base = load_model(ROOT / "configs" / "train_paper.yaml", TrainArgs)
    with tempfile.TemporaryDirectory() as tmp:
        full = train(base.model_copy(update={"out_dir": tmp}), progress=False)
        single = train(base.model_copy(update={"out_dir": tmp, "batch_episodes": 1, "total_episodes": args.sample}),
                       progress=False)
    print(f"batched ({base.batch_episodes} episodes per update): {full['episodes']} episodes in {full['seconds']:.1f} s "
          f"= {full['episodes_per_s']:.0f} episodes/s (target <= 30 s: {30 / full['seconds']:.2f}x margin)")
    print(f"one episode per update: {single['episodes_per_s']:.1f} episodes/s "
          f"-> 10,000 episodes would take {10_000 / single['episodes_per_s']:.0f} s; "
          f"batching is {full['episodes_per_s'] / single['episodes_per_s']:.1f}x faster")


if __name__ == "__main__":
    main()
