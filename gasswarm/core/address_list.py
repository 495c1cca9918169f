"""AddressList: the IPv4 addresses a door admits, as a config writes them out: an address, an
address and port, or a network. No wildcard unless one is written."""

from __future__ import annotations

import ipaddress


def parse_address(entry: str) -> tuple[ipaddress.IPv4Network, int | None]:
    """'192.168.1.10', '192.168.1.10:14550' or '192.168.1.0/24' -> (network, port or None);
    ValueError naming the entry."""
    host, port = entry, None
    if entry.count(":") == 1:
        host, port_text = entry.split(":")
        if not port_text.isdigit() or not 0 < int(port_text) < 65536:
            raise ValueError(f"{entry!r}: the port must be 1-65535")
        port = int(port_text)
    try:
        return ipaddress.IPv4Network(host, strict=False), port
    except ValueError:
        raise ValueError(f"{entry!r} is not an IPv4 address, ADDRESS:PORT or a network (A.B.C.D/N)") from None


class AddressList:
    """The addresses ground stations may send from (unsigned setups): written out in the
    config, no wildcard unless one is written."""

    def __init__(self, entries: tuple[str, ...] = ()) -> None:
        self.entries = [parse_address(e) for e in entries]

    def admits(self, addr: tuple[str, int]) -> bool:
        ip = ipaddress.IPv4Address(addr[0])
        return any(ip in net and (port is None or port == addr[1]) for net, port in self.entries)
