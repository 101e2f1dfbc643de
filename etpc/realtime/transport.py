"""Sockets, addresses and the sample clock of the real-time nodes.

* :func:`parse_address` and :func:`open_socket`: one UDP socket per node, bound to
  ``--listen`` (default 127.0.0.1, ephemeral port) or inherited from the parent process
  (``--fd``), with a 4 MiB receive buffer so that a flood of junk does not make the kernel drop
  real packets; a port in use or an address beyond loopback without a key is one
  :class:`NodeError` line.
* :class:`SampleClock`: the 100 Hz grid of the run, sample k at ``epoch + (k + phase) T``
  (T the sampling period divided by ``speed``), on ``time.monotonic_ns``. It sleeps to
  ``spin`` before the deadline and busy-waits the rest: ``time.sleep`` alone wakes 0.1-0.3 ms
  late, which is a tenth of a sample at 4x speed.
"""

from __future__ import annotations

import ipaddress
import socket
import time

__all__ = ["NodeError", "parse_address", "is_loopback", "open_socket", "check_exposure",
           "SampleClock", "drain", "RCVBUF"]

RCVBUF = 4 << 20


class NodeError(Exception):
    """A node cannot start or run: one line, exit status 2."""


def parse_address(text: str, option: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[v6]:PORT`` for IPv6) as ``(host, port)``.

    Examples
    --------
    >>> parse_address("127.0.0.1:9000", "--listen")
    ('127.0.0.1', 9000)
    """
    host, sep, port = str(text).rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise NodeError(f"{option}: expected HOST:PORT with a port in 0..65535, got {text!r}")
    return host, int(port)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_exposure(addresses, key: bytes | None) -> None:
    """Refuse any address beyond loopback (``[(option, (host, port))]``) when there is no key.

    Examples
    --------
    >>> try:
    ...     check_exposure([("--peer", ("10.0.0.2", 9000))], None)
    ... except NodeError as exc:
    ...     print(str(exc)[:36])
    --peer: 10.0.0.2 is beyond 127.0.0.1
    """
    for option, (host, _) in addresses:
        if not is_loopback(host) and key is None:
            raise NodeError(f"{option}: {host} is beyond 127.0.0.1; a node that leaves "
                            "loopback needs --key FILE (shared HMAC-SHA256 key)")


def open_socket(listen: tuple[str, int] | None = None, fd: int | None = None) -> socket.socket:
    """The node's UDP socket: inherited descriptor ``fd``, or a new one bound to ``listen``."""
    if fd is not None:
        sock = socket.socket(fileno=fd)
    else:
        host, port = listen if listen is not None else ("127.0.0.1", 0)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise NodeError(f"--listen {host}:{port}: {exc.strerror or exc}") from None
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
    sock.setblocking(False)
    return sock


def drain(sock: socket.socket, limit: int = 100_000) -> list[tuple[bytes, int]]:
    """Every datagram waiting on ``sock`` (at most ``limit``) with its receive time, ns."""
    out = []
    for _ in range(limit):
        try:
            data = sock.recv(65535)
        except (BlockingIOError, InterruptedError):
            break
        except OSError:          # e.g. ICMP port unreachable reported on a later recv
            continue
        out.append((data, time.monotonic_ns()))
    return out


class SampleClock:
    """Wall-clock instants of the samples of a run.

    Parameters
    ----------
    epoch_ns : int
        ``time.monotonic_ns()`` of sample 0.
    Ts : float
        Sampling period of the scenario, s.
    speed : float
        The run goes ``speed`` times faster than real time.
    spin_ns : int
        Busy-wait this long before each deadline instead of sleeping.

    Examples
    --------
    >>> c = SampleClock(0, 0.01, speed=4)
    >>> c.period_ns, c.at(3, 0.5)
    (2500000, 8750000)
    """

    def __init__(self, epoch_ns: int, Ts: float, speed: float = 1.0, spin_ns: int = 300_000):
        self.epoch_ns = int(epoch_ns)
        self.period_ns = int(round(Ts * 1e9 / speed))
        self.spin_ns = int(spin_ns)

    def at(self, k: float, phase: float = 0.0) -> int:
        """Instant of sample ``k`` plus ``phase`` periods, ns."""
        return self.epoch_ns + int(round((k + phase) * self.period_ns))

    def sample_of(self, t_ns: int, phase: float = 0.0) -> float:
        """The (fractional) sample index at ``t_ns``."""
        return (t_ns - self.epoch_ns) / self.period_ns - phase

    def wait_until(self, t_ns: int) -> int:
        """Return at ``t_ns`` (or at once when it has passed): the lateness, ns (>= 0)."""
        now = time.monotonic_ns()
        rest = t_ns - now - self.spin_ns
        if rest > 0:
            time.sleep(rest / 1e9)
        now = time.monotonic_ns()
        while now < t_ns:
            now = time.monotonic_ns()
        return now - t_ns
