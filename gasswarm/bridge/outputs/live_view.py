"""The live terminal view (rich): one row per vehicle, while the vehicles' threads fly."""

from __future__ import annotations

import threading
import time
from typing import Callable

from rich.table import Table


def render(runs, elapsed_s: float) -> Table:
    table = Table(title=f"gasswarm  t = {elapsed_s:6.1f} s (vehicle time)", expand=False)
    for col, justify in (("vehicle", "left"), ("phase", "left"), ("mode", "left"), ("armed", "center"),
                         ("north m", "right"), ("east m", "right"), ("alt m", "right"), ("flown m", "right"),
                         ("sensor mean", "right"), ("command", "left")):
        table.add_column(col, justify=justify)
    for r in runs:
        s = r.last_state
        pos = ("-", "-", "-") if s is None else (f"{s.pos_ned_m[0]:.1f}", f"{s.pos_ned_m[1]:.1f}", f"{s.alt_rel_m:.1f}")
        level = "-" if r.last_level is None else f"{r.last_level:.2f}"
        phase = str(r.phase) if not r.outcome else f"{r.phase} ({r.outcome})"
        style = "red" if r.error else ("green" if r.outcome == "source_found" else "")
        table.add_row(r.name, phase, s.mode if s else "-", "yes" if s and s.armed else "no", *pos,
                      f"{r.path_length_m:.1f}", level, r.last_reason, style=style)
    return table


def watch(threads: list[threading.Thread], runs, messages: list[str], elapsed_s: Callable[[], float],
          live: bool) -> None:
    """Until every thread has ended: the table and the log lines as they come (live), or just
    the wait (the runner's log function prints the lines then)."""
    if not live:
        while any(t.is_alive() for t in threads):
            time.sleep(0.1)
        return
    from rich.console import Console
    from rich.live import Live

    with Live(render(runs, 0.0), console=Console(stderr=True), refresh_per_second=4) as view:
        shown = 0
        while any(t.is_alive() for t in threads):
            time.sleep(0.25)
            for m in messages[shown:]:
                view.console.print(m)
            shown = len(messages)
            view.update(render(runs, elapsed_s()))
        for m in messages[shown:]:
            view.console.print(m)
