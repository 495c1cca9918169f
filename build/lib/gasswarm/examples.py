"""The example scenarios that ship with the package (gasswarm/configs/): found, listed and copied
out to edit, so an installed wheel flies its demo from any directory."""

from __future__ import annotations

import shutil
from pathlib import Path

EXAMPLES_DIR = Path(__file__).resolve().parent / "configs"


class ExampleError(LookupError):
    """No such example; the message lists the ones there are."""


def names() -> list[str]:
    return sorted(p.name for p in EXAMPLES_DIR.iterdir() if p.suffix in (".yaml", ".dbc"))


def path(name: str) -> Path:
    """The shipped file `name` (with or without .yaml)."""
    for candidate in (name, f"{name}.yaml"):
        p = EXAMPLES_DIR / candidate
        if p.is_file() and p.parent == EXAMPLES_DIR:
            return p
    raise ExampleError(f"no example {name!r}; there are: {', '.join(names())}")


def summary(name: str) -> str:
    """The first line of the file's header comment."""
    for line in path(name).read_text().splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
        if line.strip():
            break
    return ""


def copy_out(name: str | None, to_dir: Path) -> list[Path]:
    """Copy one example (or all, name None) into `to_dir`; a CAN example brings its DBC along.
    Existing files are not overwritten."""
    to_dir.mkdir(parents=True, exist_ok=True)
    wanted = names() if name is None else [path(name).name]
    if name is not None and "kind: can" in path(name).read_text():
        wanted.append("gas_sensor_array.dbc")
    out = []
    for n in dict.fromkeys(wanted):
        target = to_dir / n
        if target.exists():
            raise ExampleError(f"{target} exists: not overwritten (remove it, or choose another --to)")
        shutil.copy(EXAMPLES_DIR / n, target)
        out.append(target)
    return out
