"""Who may come through the relay's doors: the addresses a config writes out (AddressList,
core/address_list.py), the ground stations a udpin output has admitted (Clients: few, each dropped after a silence), and a
rate cap per source (TokenBucket) plus one for all strangers together, so that no flood costs
more than a recvfrom per datagram."""

from __future__ import annotations

from collections import OrderedDict
from typing import Callable

from gasswarm.mavlink.dialect import mavlink


class TokenBucket:
    """At most `rate_hz` events a second on average, `burst` at once (wall seconds)."""

    def __init__(self, rate_hz: float, burst: float, now_s: float) -> None:
        self.rate_hz, self.burst = rate_hz, burst
        self._tokens, self._t = burst, now_s

    def allow(self, now_s: float) -> bool:
        self._tokens = min(self.burst, self._tokens + (now_s - self._t) * self.rate_hz)
        self._t = now_s
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


STRANGERS_HZ = 200.0  # frames a second read from sources not admitted, all together
STRANGER_IP_HZ = 20.0  # and from any one IP address of them: one flooding host starves only itself
STRANGER_IPS = 1024  # IP addresses remembered for that; the longest quiet is forgotten first
IDENTITY_HELD_S = 3.0  # a GCS identity heard this recently keeps its address (a GCS beats at 1 Hz)


class StrangerBudget:
    """What may be read from sources not admitted (signed auth reads a frame to check it)."""

    def __init__(self, now_s: float) -> None:
        self._all = TokenBucket(STRANGERS_HZ, STRANGERS_HZ, now_s)
        self._by_ip: OrderedDict[str, TokenBucket] = OrderedDict()

    def allow(self, ip: str, now_s: float) -> bool:
        bucket = self._by_ip.pop(ip, None) or TokenBucket(STRANGER_IP_HZ, STRANGER_IP_HZ, now_s)
        self._by_ip[ip] = bucket
        if len(self._by_ip) > STRANGER_IPS:
            self._by_ip.popitem(last=False)
        return bucket.allow(now_s) and self._all.allow(now_s)


class Client:
    """One admitted ground station: where it sends from, its own parser (a stranger's garbage
    cannot corrupt its stream), its rate cap, and when it was last heard."""

    def __init__(self, addr: tuple[str, int], rate_hz: float, now_s: float) -> None:
        self.addr = addr
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.bucket = TokenBucket(rate_hz, burst=max(2.0 * rate_hz, 10.0), now_s=now_s)
        self.heard_s = now_s
        self.identity: tuple[int, int] | None = None  # (sysid, compid) its first admitted frame came from


class Clients:
    """At most `limit` clients; one silent for `timeout_s` (wall seconds) is dropped. A fixed
    client (a udpout output's GCS) is never dropped."""

    def __init__(self, limit: int, timeout_s: float, rate_hz: float, wall_clock: Callable[[], float]) -> None:
        self.limit, self.timeout_s, self.rate_hz, self._wall = limit, timeout_s, rate_hz, wall_clock
        self._clients: OrderedDict[tuple[str, int], Client] = OrderedDict()
        self._fixed: set[tuple[str, int]] = set()
        self.expired = 0

    def fix(self, addr: tuple[str, int]) -> Client:
        self._fixed.add(addr)
        return self._clients.setdefault(addr, Client(addr, self.rate_hz, self._wall()))

    def get(self, addr: tuple[str, int]) -> Client | None:
        return self._clients.get(addr)

    def admit(self, addr: tuple[str, int]) -> Client | None:
        """The client at addr, admitted now if there is room; None when full."""
        c = self._clients.get(addr)
        if c is not None:
            return c
        self.expire()
        if len(self._clients) >= self.limit + len(self._fixed):
            return None
        c = self._clients[addr] = Client(addr, self.rate_hz, self._wall())
        return c

    def claim(self, identity: tuple[int, int], addr: tuple[str, int], now_s: float) -> str | None:
        """Signed auth: one address per GCS identity while that GCS is heard. A signature proves
        the key, not the sender: frames the GCS signed for another link, relayed from elsewhere,
        must not take its place (or its telemetry). One silent for IDENTITY_HELD_S gives it up
        (a GCS restarted on a new port). None, or why not."""
        for other, c in list(self._clients.items()):
            if c.identity == identity and other != addr:
                if now_s - c.heard_s <= IDENTITY_HELD_S:
                    return "identity_in_use"
                if other not in self._fixed:
                    del self._clients[other]
        return None

    def expire(self) -> None:
        now = self._wall()
        for addr in [a for a, c in self._clients.items() if a not in self._fixed and now - c.heard_s > self.timeout_s]:
            del self._clients[addr]
            self.expired += 1

    def addresses(self) -> list[tuple[str, int]]:
        return list(self._clients)

    def __len__(self) -> int:
        return len(self._clients)
