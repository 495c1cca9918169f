"""`train(args)`: the run's algorithm (REINFORCE or PPO) by `args.algorithm`."""

from __future__ import annotations

from gasswarm.rl.run import TrainArgs


def train(args: TrainArgs, progress: bool = True, log=print, report=None) -> dict:
    """report(episodes, windowed reward): after every update (a sweep's trial reports it to Ray Tune)."""
    if args.algorithm == "ppo":
        from gasswarm.rl.ppo import train as run
    else:
        from gasswarm.rl.reinforce import train as run
    return run(args, progress=progress, log=log, report=report)
