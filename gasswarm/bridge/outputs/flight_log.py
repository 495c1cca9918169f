"""FlightLog: one line per vehicle per control tick, JSON lines or CSV, flushed line by line so a
run that is killed leaves a log complete up to its last line."""

from __future__ import annotations

import csv
import json
import threading
from pathlib import Path

COLUMNS = ("t_s", "vehicle", "boot_s", "pos_n_m", "pos_e_m", "pos_d_m", "alt_rel_m", "vel_n_mps", "vel_e_mps",
           "vel_d_mps", "yaw_rad", "mode", "armed", "values", "valid", "cmd_vn_mps", "cmd_ve_mps", "cmd_vd_mps",
           "hold", "reason", "limits", "nearest_m")


class FlightLog:
    def __init__(self, path: Path, fmt: str = "jsonl") -> None:
        if fmt not in ("jsonl", "csv"):
            raise ValueError(f"log format must be 'jsonl' or 'csv', got {fmt!r}")
        self.path = Path(path)
        self.fmt = fmt
        self._lock = threading.Lock()
        self._file = open(self.path, "w", buffering=1, newline="")
        self._csv = None
        if fmt == "csv":
            self._csv = csv.DictWriter(self._file, fieldnames=COLUMNS)
            self._csv.writeheader()
        self.lines = 0

    def write(self, record: dict) -> None:
        with self._lock:
            if self._file.closed:
                return
            if self._csv is not None:
                row = dict(record)
                for key in ("values", "valid", "limits"):
                    row[key] = ";".join(str(x) for x in row.get(key, ()))
                self._csv.writerow(row)
            else:
                self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
            self._file.flush()
            self.lines += 1

    def close(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.close()


def read_log(path: Path) -> list[dict]:
    """Read a JSON-lines or CSV flight log back (numbers parsed for CSV)."""
    path = Path(path)
    if path.suffix == ".csv":
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        for r in rows:
            for k in COLUMNS:
                if k in ("vehicle", "mode", "reason"):
                    continue
                if k == "limits":
                    r[k] = [x for x in r[k].split(";") if x]
                    continue
                if k in ("values", "valid"):
                    r[k] = [json.loads(x.lower()) for x in r[k].split(";") if x]
                elif k in ("armed", "hold"):
                    r[k] = r[k] == "True"
                elif r[k] == "":  # None written (nearest_m of a vehicle flying alone)
                    r[k] = None
                else:
                    r[k] = float(r[k])
        return rows
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]
