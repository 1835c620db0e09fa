"""Two hosts on one machine for tests: network namespaces joined by a veth pair.

`TwoHosts` makes namespaces ``tmA<pid>`` and ``tmB<pid>`` with one veth pair between them
(10.77.<n>.1/24 and 10.77.<n>.2/24, addresses of the test's own, no route anywhere else) and
loopback up in each; it deletes both on exit. A process runs "on" a host with `command`
(``ip netns exec NAME ...``). `cut(seconds)` takes the link down and up again, as a cable pulled
out and plugged back. Needs root and iproute2; `available()` says whether this machine has them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Sequence

IP = shutil.which("ip") or "/usr/sbin/ip"
TIMEOUT_S = 10.0


def available() -> bool:
    """Whether namespaces can be made here (root, iproute2)."""
    if os.geteuid() != 0 or not os.path.exists(IP):
        return False
    probe = f"tmprobe{os.getpid()}"
    made = subprocess.run([IP, "netns", "add", probe], capture_output=True, timeout=TIMEOUT_S)
    if made.returncode != 0:
        return False
    subprocess.run([IP, "netns", "delete", probe], capture_output=True, timeout=TIMEOUT_S)
    return True


def _ip(*args: str) -> None:
    done = subprocess.run([IP, *args], capture_output=True, text=True, timeout=TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


class TwoHosts:
    """Hosts ``a`` and ``b`` (namespaces) with addresses `address_a` and `address_b`."""

    def __init__(self, subnet: int | None = None) -> None:
        tag = os.getpid() % 100_000
        subnet = subnet if subnet is not None else tag % 250
        self.names = {"a": f"tmA{tag}", "b": f"tmB{tag}"}
        self.links = {"a": f"tva{tag}", "b": f"tvb{tag}"}
        self.address = {"a": f"10.77.{subnet}.1", "b": f"10.77.{subnet}.2"}

    def __enter__(self) -> TwoHosts:
        try:
            for host in ("a", "b"):
                _ip("netns", "add", self.names[host])
            _ip("link", "add", self.links["a"], "type", "veth", "peer", "name", self.links["b"])
            for host in ("a", "b"):
                ns, link = self.names[host], self.links[host]
                _ip("link", "set", link, "netns", ns)
                _ip("-n", ns, "addr", "add", f"{self.address[host]}/24", "dev", link)
                _ip("-n", ns, "link", "set", link, "up")
                _ip("-n", ns, "link", "set", "lo", "up")
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *_exc: object) -> None:
        for name in self.names.values():  # deleting a namespace deletes its end of the pair
            subprocess.run([IP, "netns", "delete", name], capture_output=True, timeout=TIMEOUT_S)
        # A pair made but not yet moved into the namespaces is still here: gone with either end.
        subprocess.run(
            [IP, "link", "delete", self.links["a"]], capture_output=True, timeout=TIMEOUT_S
        )

    def command(self, host: str, args: Sequence[str]) -> list[str]:
        """`args` run on `host`."""
        return [IP, "netns", "exec", self.names[host], *args]

    def cut(self, seconds: float) -> None:
        """The link between the hosts down for `seconds`, then up again."""
        _ip("-n", self.names["a"], "link", "set", self.links["a"], "down")
        try:
            time.sleep(seconds)
        finally:
            _ip("-n", self.names["a"], "link", "set", self.links["a"], "up")
