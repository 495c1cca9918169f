"""The live terminal view (rich): one row per vehicle."""

from __future__ import annotations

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
        phase = r.phase if not r.outcome else f"{r.phase} ({r.outcome})"
        style = "red" if r.error else ("green" if r.outcome == "source_found" else "")
        table.add_row(r.name, phase, s.mode if s else "-", "yes" if s and s.armed else "no", *pos,
                      f"{r.path_length_m:.1f}", level, r.last_reason, style=style)
    return table
