import re
import threading
from pathlib import Path

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_log_lines_from_many_threads_stay_whole(capfd):
    """Without the live view every vehicle's thread and both loops print to stderr at once."""
    runner = SwarmRunner(load_scenario(ROOT / "configs" / "demo.yaml"), live=False)

    def spam(k):
        for i in range(500):
            runner.log(f"vehicle{k}: message {i}")

    threads = [threading.Thread(target=spam, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    lines = capfd.readouterr().err.splitlines()
    assert len(lines) == 2000 and all(re.fullmatch(r"vehicle\d: message \d+", line) for line in lines)
    assert len(runner.messages) == 2000
