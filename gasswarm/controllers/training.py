"""`train(args)`: the run's algorithm (REINFORCE or PPO) by `args.algorithm`."""

from __future__ import annotations

from gasswarm.controllers.training_run import TrainArgs


def train(args: TrainArgs, progress: bool = True, log=print) -> dict:
    if args.algorithm == "ppo":
        from gasswarm.controllers.ppo import train as run
    else:
        from gasswarm.controllers.reinforce import train as run
    return run(args, progress=progress, log=log)
