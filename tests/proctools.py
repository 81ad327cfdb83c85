"""What a process tree is and where it listens, read from /proc (Linux), for tests.

Tests use these to show that what they started ends (no orphans) and that a server they
started listens on loopback only, without depending on psutil.
"""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass


def proc_stat(pid: int) -> tuple[str, int, int] | None:
    """Returns (state, parent pid, start time in clock ticks) of a process, or None if gone."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            text = handle.read()
    except OSError:
        return None
    # The command name (field 2) may hold spaces and parentheses: split after it.
    fields = text[text.rindex(")") + 2 :].split()
    return fields[0], int(fields[1]), int(fields[19])


def processes() -> dict[int, tuple[str, int, int]]:
    """Returns ``proc_stat`` of every process on the machine, by pid."""
    found = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (stat := proc_stat(int(entry))) is not None:
            found[int(entry)] = stat
    return found


def descendants(root: int) -> dict[int, int]:
    """Returns {pid: start time} of every live process below ``root`` (not ``root`` itself).

    The start time tells a process from a later one that reuses its pid (``alive``).
    """
    children: dict[int, list[tuple[int, int]]] = {}
    for pid, (_, parent, start) in processes().items():
        children.setdefault(parent, []).append((pid, start))
    found, todo = {}, [root]
    while todo:
        for pid, start in children.get(todo.pop(), []):
            found[pid] = start
            todo.append(pid)
    return found


def alive(pid: int, start: int) -> bool:
    """Whether the process ``pid`` that started at ``start`` still runs (zombies count as ended)."""
    stat = proc_stat(pid)
    return stat is not None and stat[2] == start and stat[0] not in ("Z", "X")


@dataclass(frozen=True)
class Listener:
    """One listening TCP socket of a process.

    Attributes:
        pid: the process that holds it.
        command: its command name (``/proc/PID/comm``).
        address: the address it is bound to ("0.0.0.0" and "::" mean every interface).
        port: the port.
    """

    pid: int
    command: str
    address: str
    port: int


def _decode_address(hex_address: str, family: int) -> str:
    raw = bytes.fromhex(hex_address)
    # /proc/net/tcp* prints each 32-bit word in host (little-endian) order.
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    return socket.inet_ntop(family, words)


def _listening_sockets(pid: int) -> dict[int, tuple[str, int]]:
    """Socket inode -> (address, port) of every listening TCP socket in ``pid``'s namespace."""
    found = {}
    for name, family in (("tcp", socket.AF_INET), ("tcp6", socket.AF_INET6)):
        try:
            with open(f"/proc/{pid}/net/{name}") as handle:
                lines = handle.readlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[3] != "0A":  # TCP_LISTEN
                continue
            address, port = fields[1].split(":")
            found[int(fields[9])] = (_decode_address(address, family), int(port, 16))
    return found


def listeners(pid: int) -> list[Listener]:
    """Returns the listening TCP sockets held by ``pid`` and its descendants."""
    sockets = _listening_sockets(pid)
    found = []
    for process in [pid, *descendants(pid)]:
        try:
            fds = os.listdir(f"/proc/{process}/fd")
            with open(f"/proc/{process}/comm") as handle:
                command = handle.read().strip()
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{process}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("socket:["):
                inode = int(target[len("socket:[") : -1])
                if inode in sockets:
                    found.append(Listener(process, command, *sockets[inode]))
    return found


def interfaces(pid: int) -> list[str]:
    """Returns the network interfaces of ``pid``'s network namespace (``/proc/PID/net/dev``)."""
    with open(f"/proc/{pid}/net/dev") as handle:
        return [line.split(":")[0].strip() for line in handle.readlines()[2:]]
