"""The TCP sockets listening (on loopback or beyond it), from /proc/net/tcp and tcp6, of the
processes a filter on their command line picks."""

import ipaddress
import os
from pathlib import Path


def _address(hex_ip: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    raw = bytes.fromhex(hex_ip)
    if len(raw) == 4:
        return ipaddress.IPv4Address(raw[::-1])
    # tcp6: four 32-bit words, each in host (little-endian) order
    return ipaddress.IPv6Address(b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))


def _socket_inodes(picked) -> set[str]:
    inodes = set()
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            if not picked(cmdline):
                continue
            for fd in os.listdir(f"/proc/{pid}/fd"):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:  # gone, or not ours to read
            continue
    return inodes


def listeners(picked) -> set[tuple[str, int, bool]]:
    """Every listening TCP socket of the picked processes: (address, port, on loopback)."""
    inodes = _socket_inodes(picked)
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        path = Path(table)
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A" or fields[9] not in inodes:  # LISTEN, one of theirs
                continue
            ip_hex, port_hex = fields[1].split(":")
            ip = _address(ip_hex)
            mapped = getattr(ip, "ipv4_mapped", None)
            found.add((str(ip), int(port_hex, 16), ip.is_loopback or (mapped is not None and mapped.is_loopback)))
    return found
