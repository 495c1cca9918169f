"""Where an experiment's units of work run: in this process (the default), in a local process
pool (`--jobs N`), or on a Ray cluster (`--cluster ray`). Every backend returns the same results
for the same tasks, in the tasks' order; see docs/cluster.md."""

from gasswarm.experiments.executors.base import Executor, ExecutorError, Task, TaskCounts
from gasswarm.experiments.executors.choice import ExecutorChoice

__all__ = ["Executor", "ExecutorChoice", "ExecutorError", "Task", "TaskCounts"]
