"""SerialAsciiBoard: a gas-sensor board that prints one line of readings per sample over a
serial port, "v0,v1,...,vN-1\n" (an Arduino with analogue sensors, say).

Any pyserial URL: /dev/ttyUSB0, or socket://HOST:PORT for a board behind a serial-to-network
bridge (and for the tests). A reader thread keeps the latest line; a sensor whose value is not
a number, or a line older than `stale_s`, is invalid. Written against gasswarm.api only.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import serial
from pydantic import BaseModel, ConfigDict, Field

from gasswarm.api import SensorArray, SensorGeometry, VehicleState


class SerialAsciiBoard(SensorArray):
    api_version = 1

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")

        url: str = Field(min_length=1, description="a pyserial URL: /dev/ttyUSB0, socket://HOST:PORT, ...")
        baudrate: int = Field(115200, gt=0)
        gain: float = 1.0  # value = gain * raw + offset
        offset: float = 0.0
        stale_s: float = Field(1.0, gt=0)

    def __init__(self, geometry: SensorGeometry, url: str, baudrate: int = 115200, gain: float = 1.0,
                 offset: float = 0.0, stale_s: float = 1.0) -> None:
        super().__init__(geometry, calibration=lambda raw: gain * raw + offset)
        self.stale_s = stale_s
        self.port = serial.serial_for_url(url, baudrate=baudrate, timeout=0.2)
        self._latest = np.full(geometry.count, np.nan)
        self._wall_s = -np.inf  # when the latest line arrived (time.monotonic)
        self.lines, self.bad_lines = 0, 0
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._read, name=f"serial-board {url}", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        buf = b""
        while not self._closed.is_set():
            try:
                chunk = self.port.read(256)
            except (serial.SerialException, OSError):
                if self._closed.is_set():
                    return
                time.sleep(0.1)
                continue
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                self._parse(line)

    def _parse(self, line: bytes) -> None:
        fields = line.strip().split(b",")
        if len(fields) != self.geometry.count:
            self.bad_lines += 1
            return
        values = np.full(self.geometry.count, np.nan)
        for i, f in enumerate(fields):
            try:
                values[i] = float(f)
            except ValueError:
                pass  # that sensor is invalid this sample
        with self._lock:
            self._latest, self._wall_s = values, time.monotonic()
            self.lines += 1

    def _sample(self, state: VehicleState, time_s: float):
        with self._lock:
            values, age_s = self._latest.copy(), time.monotonic() - self._wall_s
        fresh = age_s <= self.stale_s
        return values, np.isfinite(values) & fresh, {"age_s": np.full(values.shape, age_s if fresh else np.inf)}

    def close(self) -> None:
        # the reader first (its read returns within the port's 0.2 s timeout): closing the port
        # under a read in progress raises inside pyserial's socket handler
        self._closed.set()
        self._thread.join(timeout=1.0)
        self.port.close()
