"""The datagram layout shared by the plant, controller and shim nodes, and its validator.

One layout, version 1, network byte order, built with :mod:`struct` (never pickle). The full
byte-offset table is in docs/realtime.md:

======  =====  ========  ================================================================
offset  bytes  format    field
======  =====  ========  ================================================================
0       4      ``4s``    magic ``b"ETPC"``
4       1      ``B``     version (1)
5       1      ``B``     kind: 1 sensor, 2 control, 3 heartbeat, 4 hello, 5 start, 6 stop
6       2      ``H``     payload length n (float64 values)
8       8      ``q``     sample timestamp k (the sender's sample index)
16      8      ``q``     sender's clock, ``time.monotonic_ns()``
24      8      ``q``     ack: timestamp of the control packet the actuator applied over
                         [k−1, k) (sensor packets; −1: none yet, or not applicable)
32      8 n    ``nd``    payload, float64
32+8n   32     ``32s``   HMAC-SHA256 of bytes 0 .. 32+8n, only when the nodes share a key
======  =====  ========  ================================================================

The payload length of each kind is fixed by the scenario (:func:`payload_lengths`): p values
(ỹ_k) for a sensor packet, m (u_k) for a control packet, 3 for start (offset of sample 0 from
the send instant in ns, speed, samples), none for the others. A receiver accepts a datagram
only when every check of :meth:`Validator.check` passes, and counts every other one under the
first reason it failed (:data:`REASONS`).
"""

from __future__ import annotations

import hmac
import math
import struct
from dataclasses import dataclass, field
from hashlib import sha256
from pathlib import Path

__all__ = ["MAGIC", "VERSION", "SENSOR", "CONTROL", "HEARTBEAT", "HELLO", "START", "STOP",
           "KIND_NAMES", "HEADER", "TAG_SIZE", "REASONS", "Packet", "encode", "payload_lengths",
           "load_key", "Validator"]

MAGIC = b"ETPC"
VERSION = 1
SENSOR, CONTROL, HEARTBEAT, HELLO, START, STOP = 1, 2, 3, 4, 5, 6
KIND_NAMES = {SENSOR: "sensor", CONTROL: "control", HEARTBEAT: "heartbeat", HELLO: "hello",
              START: "start", STOP: "stop"}
HEADER = struct.Struct("!4sBBHqqq")
TAG_SIZE = 32
REASONS = ("size", "magic", "version", "kind", "hmac", "nonfinite", "window")
_MIN_KEY = 16


@dataclass(frozen=True)
class Packet:
    """A decoded datagram."""

    kind: int
    k: int
    sent_ns: int
    ack: int
    payload: tuple


def payload_lengths(p: int, m: int) -> dict[int, int]:
    """Payload length of each kind for a plant with p measured outputs and m inputs.

    Examples
    --------
    >>> payload_lengths(1, 1)[SENSOR], payload_lengths(2, 3)[CONTROL], payload_lengths(1, 1)[START]
    (1, 3, 3)
    """
    return {SENSOR: p, CONTROL: m, HEARTBEAT: 0, HELLO: 0, START: 3, STOP: 0}


def encode(kind: int, k: int, sent_ns: int, payload=(), ack: int = -1,
           key: bytes | None = None) -> bytes:
    """One datagram of the layout above (with the HMAC trailer when ``key`` is given).

    Examples
    --------
    >>> data = encode(SENSOR, 7, 123, [0.5], ack=5)
    >>> len(data), data[:4]
    (40, b'ETPC')
    >>> len(encode(SENSOR, 7, 123, [0.5], ack=5, key=b"k" * 32))
    72
    """
    values = [float(v) for v in payload]
    data = HEADER.pack(MAGIC, VERSION, kind, len(values), k, sent_ns, ack) + \
        struct.pack(f"!{len(values)}d", *values)
    if key is not None:
        data += hmac.new(key, data, sha256).digest()
    return data


def load_key(path: str | Path) -> bytes:
    """The shared HMAC key in ``path`` (surrounding whitespace stripped, at least 16 bytes).

    Raises
    ------
    ValueError
        Unreadable or too short; the message names ``--key``.
    """
    try:
        key = Path(path).read_bytes().strip()
    except OSError as exc:
        raise ValueError(f"--key: cannot read {str(path)!r} ({exc.strerror or exc})") from None
    if len(key) < _MIN_KEY:
        raise ValueError(f"--key: {str(path)!r} must hold at least {_MIN_KEY} bytes of key")
    return key


@dataclass
class Validator:
    """The receiver's checks, in order: size, magic, version, kind, HMAC, finiteness, window.

    Parameters
    ----------
    lengths : dict
        Payload length of each kind this receiver accepts (:func:`payload_lengths`, filtered).
    key : bytes, optional
        Shared key: every datagram must then carry a valid HMAC-SHA256 trailer.
    window : (int, int)
        ``k`` must lie in [lo, hi]; the receiver moves it as its sample index advances
        (kinds hello, start and stop are exempt: they carry no sample of the run).

    Attributes
    ----------
    dropped : dict
        Reason -> number of datagrams rejected for it.
    accepted : int

    Examples
    --------
    >>> v = Validator(payload_lengths(1, 1), window=(0, 10))
    >>> v.check(encode(SENSOR, 3, 0, [0.1])).k
    3
    >>> v.check(encode(SENSOR, 30, 0, [0.1])), v.check(b"junk"), v.check(encode(SENSOR, 3, 0,
    ...                                                                         [float("nan")]))
    (None, None, None)
    >>> v.dropped["window"], v.dropped["size"], v.dropped["nonfinite"], v.accepted
    (1, 1, 1, 1)
    """

    lengths: dict
    key: bytes | None = None
    window: tuple = (0, 0)
    dropped: dict = field(default_factory=lambda: dict.fromkeys(REASONS, 0))
    accepted: int = 0

    @property
    def malformed(self) -> int:
        """Every datagram rejected, whatever the reason."""
        return sum(self.dropped.values())

    def _drop(self, reason):
        self.dropped[reason] += 1
        return None

    def check(self, data: bytes) -> Packet | None:
        """The decoded packet, or None (and one more count under its reason)."""
        size = len(data)
        if size < HEADER.size:
            return self._drop("size")
        magic, version, kind, count, k, sent_ns, ack = HEADER.unpack_from(data)
        if magic != MAGIC:
            return self._drop("magic")
        if version != VERSION:
            return self._drop("version")
        if kind not in self.lengths:
            return self._drop("kind")
        tag = TAG_SIZE if self.key is not None else 0
        if count != self.lengths[kind] or size != HEADER.size + 8 * count + tag:
            return self._drop("size")
        body = size - tag
        if tag and not hmac.compare_digest(data[body:],
                                           hmac.new(self.key, data[:body], sha256).digest()):
            return self._drop("hmac")
        payload = struct.unpack_from(f"!{count}d", data, HEADER.size)
        if not all(math.isfinite(v) for v in payload):
            return self._drop("nonfinite")
        if kind in (SENSOR, CONTROL, HEARTBEAT):
            lo, hi = self.window
            if not lo <= k <= hi or not -1 <= ack <= k:
                return self._drop("window")
        self.accepted += 1
        return Packet(kind, k, sent_ns, ack, payload)
