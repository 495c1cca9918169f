"""`gasswarm plugins`: every controller and sensor kind the registries find (ours and installed
plugins'), where each comes from, and whether it loads."""

from __future__ import annotations

import argparse
import json

from gasswarm.config import plugins


def add_parsers(sub) -> None:
    p = sub.add_parser("plugins", help="list the controller and sensor kinds: ours and installed plugins'")
    p.add_argument("--json", action="store_true", help="machine-readable")
    p.set_defaults(run=_plugins)


def rows() -> list[dict]:
    out = []
    for group in plugins.GROUPS:
        for name, found in plugins.registered(group).items():
            for entry in found:
                row = {"group": group, "kind": name, "target": entry.target, "package": entry.distribution,
                       "batched": None, "summary": "", "error": None}
                if len(found) > 1:
                    row["error"] = f"registered by {len(found)} packages: uninstall one"
                try:
                    obj = plugins.load(entry.target, f"{name}")
                    row["summary"] = plugins.summary(obj)
                    if group == "gasswarm.controllers":
                        row["batched"] = plugins.is_config_model(obj) or callable(getattr(obj, "decide_batch", None))
                except plugins.PluginError as e:
                    row["error"] = str(e)
                out.append(row)
    return out


def _plugins(args: argparse.Namespace) -> int:
    found = rows()
    if args.json:
        print(json.dumps(found, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title="gasswarm kinds (entry points gasswarm.controllers, gasswarm.sensors)")
    for col in ("kind", "package", "class", "batch", "what it is"):
        table.add_column(col, overflow="fold")
    for group in plugins.GROUPS:
        table.add_section()
        for r in (r for r in found if r["group"] == group):
            batch = "" if r["batched"] is None else ("yes" if r["batched"] else "one at a time")
            table.add_row(f"{group.split('.')[1]}: {r['kind']}", r["package"], r["target"], batch,
                          f"[red]{r['error']}[/red]" if r["error"] else r["summary"])
    Console().print(table)
    print("kind plugin with class: \"package.module:ClassName\" flies any other (docs/plugins.md)")
    return 1 if any(r["error"] for r in found) else 0
