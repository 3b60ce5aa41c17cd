"""Lossy and broken links for multi-process tests: a private network namespace with an
nftables input chain that drops UDP (issue 5, item 6).

Why this way (measured on the CI machine, as root): the kernel has no netem qdisc, so
``tc netem`` cannot drop packets; nftables can, inside a namespace of its own (the host's
rules stay untouched, and the namespace and its rules die with it). Every node runs
inside the namespace with ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: Fast DDS otherwise talks
over shared memory between local processes, which no packet filter sees. All traffic is
on ``lo`` inside the namespace, so an input-hook rule sees every datagram once.

- :class:`NetNamespace`: ``ip netns add`` a uniquely named namespace, ``lo`` up, an empty
  filter chain; on exit SIGTERM whatever still runs in it (by pid) and delete it.
- :class:`Firewall`: the rules of that chain (random UDP loss, drop all UDP, drop the
  UDP to and from given ports), with a drop counter that survives rule changes.
- :func:`udp_ports_of`: the UDP ports a process has bound (``ss``), to cut one node off.
"""
from __future__ import annotations

import functools
import itertools
import json
import os
import re
import select
import shutil
import signal
import subprocess

TABLE = "bcbs_faults"
CHAIN = "in"
#: Environment every process in a namespace needs, so that the filter sees all DDS
#: traffic. ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` drops Fast DDS's shared-memory transport,
#: but rmw_fastrtps ignores it under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: it then
#: builds its own transports, shared memory included (measured: /dev/shm/fastrtps_port*
#: segments appear and a 30 % rule costs a topic nothing in most runs). Inside a private
#: namespace SUBNET is the loopback alone (multicast switched on for discovery), so
#: nothing leaves it.
UDP_ONLY_ENV = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
#: Seconds a process left in a namespace gets after SIGTERM before the namespace goes.
STOP_TIMEOUT_S = 10.0
_counter = itertools.count()


def _run(cmd, timeout=20.0) -> str:
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr.strip()}")
    return res.stdout


@functools.lru_cache(maxsize=1)
def unavailable_reason() -> str | None:
    """Why namespace tests cannot run here (None if they can): not root, a tool
    missing, or the kernel refuses a namespace or an nftables table in it."""
    if os.geteuid() != 0:
        return "network-namespace fault tests need root (ip netns, nftables); CI runs them as root"
    for tool in ("ip", "nft", "ss"):
        if shutil.which(tool) is None:
            return f"'{tool}' not found: install iproute2 and nftables (.ci/run does)"
    try:
        with NetNamespace.create("bcbsprobe"):
            pass
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        return f"cannot set up a network namespace with nftables here: {exc}"
    return None


class Firewall:
    """The input chain ``inet bcbs_faults in`` of one namespace.

    ``prefix`` is the command prefix that runs ``nft`` in the namespace
    (``ip netns exec NAME``), empty when this process already runs inside it.
    """

    def __init__(self, prefix=()):
        self.prefix = list(prefix)
        self._dropped_before = 0

    def _nft(self, *args) -> str:
        return _run(self.prefix + ["nft", *args])

    def setup(self) -> None:
        self._nft("add", "table", "inet", TABLE)
        self._nft("add", "chain", "inet", TABLE, CHAIN, "{ type filter hook input priority 0; policy accept; }")

    def rules(self) -> list:
        """The chain's rules as nftables JSON objects."""
        out = json.loads(self._nft("-j", "list", "chain", "inet", TABLE, CHAIN))
        return [item["rule"] for item in out["nftables"] if "rule" in item]

    def _dropped_now(self) -> int:
        total = 0
        for rule in self.rules():
            exprs = rule.get("expr", [])
            if any("drop" in e for e in exprs):
                total += sum(e["counter"]["packets"] for e in exprs if "counter" in e)
        return total

    def dropped(self) -> int:
        """UDP datagrams dropped by every rule since :meth:`setup`, also rules replaced since."""
        return self._dropped_before + self._dropped_now()

    def set_rules(self, rules) -> None:
        """Replace the chain's rules by ``rules`` (nft rule texts, in order)."""
        self._dropped_before += self._dropped_now()
        self._nft("flush", "chain", "inet", TABLE, CHAIN)
        for rule in rules:
            self._nft("add", "rule", "inet", TABLE, CHAIN, *rule.split())

    def clear(self) -> None:
        self.set_rules([])

    def set_udp_loss(self, percent: int) -> None:
        """Drop each UDP datagram with probability ``percent`` / 100 (0-100)."""
        if not 0 <= int(percent) <= 100:
            raise ValueError(f"percent = {percent!r}: must be in [0, 100]")
        if percent == 0:
            self.clear()
        elif percent == 100:
            self.drop_all_udp()
        else:
            self.set_rules([f"meta l4proto udp numgen random mod 100 lt {int(percent)} counter drop"])

    def drop_all_udp(self) -> None:
        self.set_rules(["meta l4proto udp counter drop"])

    def isolate_ports(self, ports, *, except_from=()) -> None:
        """Drop every UDP datagram to or from ``ports`` (one node's sockets), except
        those sent from ``except_from`` (e.g. the simulation clock's sockets)."""
        ports = sorted(set(int(p) for p in ports))
        if not ports:
            raise ValueError("no ports to isolate")
        allowed = sorted(set(int(p) for p in except_from))
        group = "{ " + ", ".join(str(p) for p in ports) + " }"
        rules = []
        if allowed:
            rules.append("udp sport { " + ", ".join(str(p) for p in allowed) + " } accept")
        rules += [f"udp dport {group} counter drop", f"udp sport {group} counter drop"]
        self.set_rules(rules)


class NetNamespace:
    """A private network namespace with ``lo`` up (multicast on) and an empty
    :class:`Firewall` chain."""

    def __init__(self, name: str):
        if not re.fullmatch(r"[A-Za-z0-9_]{1,40}", name):
            raise ValueError(f"name = {name!r}: letters, digits and '_' only")
        self.name = name
        self.prefix = ["ip", "netns", "exec", name]
        self.firewall = Firewall(self.prefix)
        self._created = False

    @classmethod
    def create(cls, stem: str = "bcbs") -> "NetNamespace":
        """A namespace named uniquely for this process (entered with ``with``)."""
        return cls(f"{stem}{os.getpid()}_{next(_counter)}")

    def __enter__(self):
        _run(["ip", "netns", "add", self.name])
        self._created = True
        try:
            # Multicast on lo: SUBNET discovery (see UDP_ONLY_ENV) announces by multicast.
            _run(self.prefix + ["ip", "link", "set", "lo", "up", "multicast", "on"])
            self.firewall.setup()
        except BaseException:
            self.delete()
            raise
        return self

    def __exit__(self, *exc):
        self.delete()

    def pids(self) -> list:
        """Processes running in the namespace."""
        out = _run(["ip", "netns", "pids", self.name])
        return [int(p) for p in out.split()]

    def delete(self) -> None:
        """SIGTERM what still runs inside (by pid, never SIGKILL), then delete."""
        if not self._created:
            return
        leftovers = [pid for pid in self.pids() if not _terminate(pid)]
        _run(["ip", "netns", "delete", self.name])
        self._created = False
        if leftovers:
            raise RuntimeError(f"processes {leftovers} still ran in namespace {self.name} after SIGTERM")


def _terminate(pid: int) -> bool:
    """SIGTERM ``pid`` and wait (on its pidfd) up to STOP_TIMEOUT_S; True once it is gone."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        os.kill(pid, signal.SIGTERM)
        ready, _, _ = select.select([fd], [], [], STOP_TIMEOUT_S)
        return bool(ready)
    except ProcessLookupError:
        return True
    finally:
        os.close(fd)


def udp_ports_of(pid: int, prefix=(), *, exclusive: bool = True) -> list:
    """Local UDP ports the process ``pid`` has bound, from ``ss -uanp`` (run with ``prefix``
    to look inside a namespace). With ``exclusive``, ports that other processes have bound
    too are left out: the DDS discovery multicast port is shared by every participant,
    and a rule on it would cut them all."""
    out = _run(list(prefix) + ["ss", "-H", "-u", "-a", "-n", "-p"])
    owners: dict = {}
    for line in out.splitlines():
        fields = line.split()
        # State Recv-Q Send-Q Local:Port Peer:Port Process
        port = fields[3].rsplit(":", 1)[-1] if len(fields) > 3 else ""
        if port.isdigit():
            owners.setdefault(int(port), set()).update(int(p) for p in re.findall(r"pid=(\d+),", line))
    return sorted(port for port, pids in owners.items()
                  if int(pid) in pids and (not exclusive or pids == {int(pid)}))
