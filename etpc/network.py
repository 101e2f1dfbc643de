"""The two network links of Sections 2.1-2.2: delays, losses, disorder and receiver buffers.

A :class:`Link` carries timestamped packets one way (sensor→controller or controller→actuator).
Each packet gets a transmission delay in whole samples and may be lost; disorder arises when a
later packet has a shorter delay. Delays and losses are drawn per *send instant* from the seed,
before the run, so that controllers that send at different instants still face the same
network realisation ("same delay patterns", Section 6). A hard cap N on consecutive losses is
enforced on the packets actually sent.

A :class:`ReceiverBuffer` (Assumption 2) keeps the newest timestamp, discards older arrivals
(counted as disorder), holds its packet when nothing arrives and measures d_k = k − T.

Delay bounds follow (5): h_1 = smallest transmission delay, h_2 = N + largest transmission delay.
Because a trigger holds its value between transmissions (8), (18), a stale buffer is still exact
as long as no newer packet was sent before k − h_2 (docs/theory.md, section 6);
:meth:`Link.bound_violated` tests exactly that.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from . import checks
from ._jit import kernel as kn

__all__ = [
    "DELAY_DTYPE",
    "MAX_DELAY",
    "ConstantDelay",
    "UniformDelay",
    "TraceDelay",
    "NoLoss",
    "BernoulliLoss",
    "GilbertElliottLoss",
    "TraceLoss",
    "DELAY_MODELS",
    "LOSS_MODELS",
    "model_from_table",
    "declared_bounds",
    "held",
    "Packet",
    "Link",
    "Reseeded",
    "ReceiverBuffer",
]


#: The type of drawn delays (whole samples): a batch of 1000 one-minute runs holds its two
#: links' delays in 48 MB rather than 96 MB.
DELAY_DTYPE = np.int32
#: The longest delay a model may declare (samples).
MAX_DELAY = int(np.iinfo(DELAY_DTYPE).max)

#: Send instants drawn at a time (at most): a link's realisation is drawn block after block, so
#: a run that keeps only its summary holds one block of draws whatever its duration.
BLOCK = 1 << 16


def _cycle(values, start, count):
    """Entries start..start+count−1 of ``values`` repeated without end."""
    return values[(start + np.arange(count)) % len(values)]


def held(draws, hold, k0, k1, first=0):
    """Samples k0..k1−1 of ``draws`` each held ``hold`` samples, ``draws[j]`` (rows of an
    array) covering samples [(first + j)·hold, (first + j + 1)·hold); the draws must cover
    the window. Memory is that of the window, however long the hold; with ``hold = 1`` the
    result is a view of ``draws``.

    Examples
    --------
    >>> held(np.array([1, 2, 3]), 2, 1, 5).tolist()
    [1, 2, 2, 3]
    >>> held(np.array([7]), 10**9, 0, 3).tolist()
    [7, 7, 7]
    """
    if hold == 1:  # the window's own rows (a view)
        return draws[k0 - first:k1 - first]
    start = (first + np.arange(len(draws))) * hold
    return np.repeat(draws, np.minimum(start + hold, k1) - np.maximum(start, k0), axis=0)


@dataclass(frozen=True)
class ConstantDelay:
    """Every packet takes ``value`` samples."""

    value: int

    def __post_init__(self):
        checks.whole(self.value, "delay", 0, MAX_DELAY)

    @property
    def bounds(self):
        return self.value, self.value

    def sample(self, rng, horizon, start=0):
        return np.full(horizon, self.value, dtype=DELAY_DTYPE)


@dataclass(frozen=True)
class UniformDelay:
    """Delays drawn uniformly from the integers low..high (both included).

    A new delay is drawn every ``hold`` send instants (default 1: independent per packet),
    counted from the start of each block of draws (:data:`BLOCK` send instants).
    Independent per-packet delays reorder packets so often that the newest-wins buffer sees
    mostly short delays; ``hold > 1`` models a route whose delay varies slowly.
    """

    low: int
    high: int
    hold: int = 1

    def __post_init__(self):
        checks.whole(self.low, "delay.low", 0, MAX_DELAY)
        checks.whole(self.high, "delay.high", 0, MAX_DELAY)
        checks.whole(self.hold, "delay.hold", 1)
        if self.high < self.low:
            raise ValueError(f"delay: need low <= high, got low={self.low}, high={self.high}")

    @property
    def bounds(self):
        return self.low, self.high

    def sample(self, rng, horizon, start=0):
        draws = rng.integers(self.low, self.high + 1, size=-(-horizon // self.hold),
                             dtype=np.int64)  # int64: the stream of earlier versions
        return held(draws.astype(DELAY_DTYPE), self.hold, 0, horizon)


@dataclass(frozen=True)
class TraceDelay:
    """Scripted delays: packet sent at k takes ``values[k]``; the trace repeats when it ends."""

    values: tuple

    def __post_init__(self):
        if len(self.values) == 0:
            raise ValueError("delay.values: expected a non-empty list of whole numbers >= 0")
        for v in self.values:
            checks.whole(v, "delay.values", 0, MAX_DELAY)

    @property
    def bounds(self):
        return min(self.values), max(self.values)

    def sample(self, rng, horizon, start=0):
        return _cycle(np.asarray(self.values, dtype=DELAY_DTYPE), start, horizon)


@dataclass(frozen=True)
class NoLoss:
    """No packet is lost."""

    def sample(self, rng, horizon, start=0):
        return np.zeros(horizon, dtype=bool)


@dataclass(frozen=True)
class BernoulliLoss:
    """Each packet is lost independently with probability ``p``."""

    p: float

    def __post_init__(self):
        checks.probability(self.p, "loss.p")

    def sample(self, rng, horizon, start=0):
        return rng.random(horizon) < self.p


@dataclass(frozen=True)
class GilbertElliottLoss:
    """Two-state Markov (Gilbert-Elliott) bursts, one transition per sample, starting good
    at each block of draws (:data:`BLOCK` send instants).

    Parameters
    ----------
    p_good_bad, p_bad_good : float
        Transition probabilities good→bad and bad→good per sample.
    loss_good, loss_bad : float
        Loss probability in each state (default 0 and 1: the classic Gilbert model).
    """

    p_good_bad: float
    p_bad_good: float
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self):
        for name in ("p_good_bad", "p_bad_good", "loss_good", "loss_bad"):
            checks.probability(getattr(self, name), f"loss.{name}")

    def sample(self, rng, horizon, start=0):
        flips = rng.random(horizon)
        draws = rng.random(horizon)
        lost = np.empty(horizon, dtype=bool)
        bad = False
        for k in range(horizon):
            bad = flips[k] >= self.p_bad_good if bad else flips[k] < self.p_good_bad
            lost[k] = draws[k] < (self.loss_bad if bad else self.loss_good)
        return lost


@dataclass(frozen=True)
class TraceLoss:
    """Scripted losses: packet sent at k is lost when ``lost[k]``; the trace repeats."""

    lost: tuple

    def __post_init__(self):
        if len(self.lost) == 0 or not all(isinstance(v, (bool, np.bool_)) for v in self.lost):
            raise ValueError("loss.lost: expected a non-empty list of true/false")

    def sample(self, rng, horizon, start=0):
        return _cycle(np.asarray(self.lost, dtype=bool), start, horizon)


DELAY_MODELS = {"constant": (ConstantDelay, ("value",), ()),
                "uniform": (UniformDelay, ("low", "high"), ("hold",)),
                "trace": (TraceDelay, ("values",), ())}
LOSS_MODELS = {"none": (NoLoss, (), ()),
               "bernoulli": (BernoulliLoss, ("p",), ()),
               "gilbert_elliott": (GilbertElliottLoss, ("p_good_bad", "p_bad_good"),
                                   ("loss_good", "loss_bad")),
               "trace": (TraceLoss, ("lost",), ())}


def model_from_table(table, models):
    """Build a delay or loss model from a scenario table ``{kind = ..., <its fields>}``.

    Parameters
    ----------
    table : dict
        ``kind`` plus the required (and any optional) fields of that kind.
    models : dict
        :data:`DELAY_MODELS` or :data:`LOSS_MODELS`: kind -> (class, required, optional).

    Raises
    ------
    ValueError
        Unknown kind, missing or extra fields, or a bad value.

    Examples
    --------
    >>> model_from_table({"kind": "uniform", "low": 1, "high": 17, "hold": 50}, DELAY_MODELS)
    UniformDelay(low=1, high=17, hold=50)
    """
    fields = {k: v for k, v in table.items() if k != "kind"}
    if table.get("kind") not in models:
        raise ValueError(f"kind: expected one of {', '.join(models)}")
    cls, required, optional = models[table["kind"]]
    if not set(required) <= set(fields) <= set(required) | set(optional):
        raise ValueError(f"fields: {table['kind']} takes {', '.join(required + optional)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})


def declared_bounds(delay, max_consecutive_losses, bounds=None):
    """Declared delay bounds (h_1, h_2) of a link, rule (5) unless ``bounds`` overrides it.

    Parameters
    ----------
    delay : ConstantDelay | UniformDelay | TraceDelay | dict
        The delay model, or its scenario table (``{kind = ..., ...}``).
    max_consecutive_losses : int
        N of (5).
    bounds : (int, int) or "auto" or None
        Declared bounds; ``None``/``"auto"``: h_1 = smallest delay, h_2 = N + largest delay.

    Returns
    -------
    tuple of int

    Examples
    --------
    >>> declared_bounds({"kind": "uniform", "low": 1, "high": 17}, 2)
    (1, 19)
    """
    if isinstance(delay, dict):
        delay = model_from_table(delay, DELAY_MODELS)
    N = checks.whole(max_consecutive_losses, "max_consecutive_losses")
    if bounds is None or bounds == "auto":
        lo, hi = delay.bounds
        return int(lo), int(N + hi)
    return checks.delay_bounds(bounds, "bounds")


@dataclass(frozen=True)
class Reseeded:
    """The links of a batch: ``link`` reseeded with each of ``seeds``, as
    ``[link.reseeded(s) for s in seeds]`` would give them, without building a link per seed
    (the compiled loop reads only their draws, straight into its own rows).

    Examples
    --------
    >>> link = Link(UniformDelay(1, 9, hold=3), BernoulliLoss(0.2), 2, horizon=40)
    >>> delays, loss = Reseeded(link, (4, 5)).draws(40)
    >>> [bool((delays[b] == link.reseeded(s).delays).all() and
    ...       (loss[b] == link.reseeded(s).loss_draws).all()) for b, s in enumerate((4, 5))]
    [True, True]
    """

    link: Link
    seeds: tuple

    def __len__(self) -> int:
        return len(self.seeds)

    def draws(self, count):
        """(delays, loss draws) of the first ``count`` send instants of each link, one row per
        seed: row b is ``link.reseeded(seeds[b]).draws(count)``, drawn block after block from
        the seed as :meth:`Link.draws` does."""
        block = self.link.block
        delays = np.empty((len(self.seeds), count), DELAY_DTYPE)
        loss = np.empty((len(self.seeds), count), bool)
        for b, seed in enumerate(self.seeds):
            for start, (d, lost) in zip(range(0, count, block), self.link.blocks(seed)):
                end = min(count, start + block)
                delays[b, start:end], loss[b, start:end] = d[:end - start], lost[:end - start]
        return delays, loss


@dataclass
class Packet:
    """One transmission: its timestamp (= send step), payload and fate."""

    timestamp: int
    payload: object
    arrival: int | None  # None: lost
    discarded: bool = False  # arrived after a newer packet (disorder)
    delay_at_receiver: int | None = None  # k − T measured right after its arrival

    @property
    def lost(self):
        return self.arrival is None


@dataclass
class ReceiverBuffer:
    """Receiver-side buffer of Assumption 2 (newest timestamp wins).

    Examples
    --------
    >>> buf = ReceiverBuffer()
    >>> buf.receive([Packet(3, "new", 4)], 4); buf.receive([Packet(2, "old", 5)], 5)
    >>> buf.timestamp, buf.payload, buf.disorder, buf.delay(5)
    (3, 'new', 1, 2)
    """

    timestamp: int | None = None
    payload: object = None
    received: int = 0
    disorder: int = 0

    def receive(self, packets, k):
        """Take every packet arriving at step ``k``; older than the stored one is discarded."""
        for pkt in packets:
            self.received += 1
            held = -1 if self.timestamp is None else self.timestamp
            if not kn.newer(pkt.timestamp, held):
                pkt.discarded = True
                self.disorder += 1
            else:
                self.timestamp = pkt.timestamp
                self.payload = pkt.payload
        for pkt in packets:
            pkt.delay_at_receiver = k - self.timestamp

    def delay(self, k):
        """Measured delay d_k = k − T (Section 2.2); ``None`` before the first packet."""
        return None if self.timestamp is None else k - self.timestamp


class Link:
    """One network link with per-instant delays and losses drawn from ``seed``.

    Parameters
    ----------
    delay : ConstantDelay | UniformDelay | TraceDelay
        Transmission delay model (whole samples).
    loss : NoLoss | BernoulliLoss | GilbertElliottLoss | TraceLoss
        Loss model.
    max_consecutive_losses : int
        Hard cap N (5): after N consecutive lost packets the next one gets through.
    horizon : int, optional
        The run length: send instants are drawn ``block = min(horizon, BLOCK)`` at a time
        (1024 when not given), block after block from one generator (:meth:`blocks`).
    seed : int | numpy.random.SeedSequence
        Randomness for this link only.
    bounds : (int, int), optional
        Declared (h_1, h_2); default (5): (min delay, N + max delay).
    name : str
        "sc" or "ca", used in reports.

    Examples
    --------
    >>> link = Link(ConstantDelay(1), TraceLoss((False, True, True, False)), 2, horizon=4)
    >>> buf = ReceiverBuffer()
    >>> d = []
    >>> for k in range(5):
    ...     if k < 4:
    ...         _ = link.send(k, k)
    ...     buf.receive(link.deliver(k), k)
    ...     d.append(buf.delay(k))
    >>> d[1:]
    [1, 2, 3, 1]
    """

    def __init__(self, delay, loss, max_consecutive_losses, horizon=None, seed=0, bounds=None,
                 name="link"):
        self.name = name
        self.max_consecutive_losses = checks.whole(max_consecutive_losses,
                                                  f"network.{name}.max_consecutive_losses")
        if self.max_consecutive_losses == 0 and not isinstance(loss, NoLoss):
            raise ValueError(f"network.{name}.max_consecutive_losses: must be >= 1 when the "
                             "link loses packets (0 would forbid every loss)")
        try:
            self.bounds = declared_bounds(delay, self.max_consecutive_losses, bounds)
        except ValueError as exc:
            raise ValueError(f"network.{name}.{exc}") from None
        self._models = (delay, loss)
        self.block = 1024 if horizon is None else min(max(int(horizon), 1), BLOCK)
        self._start(seed)

    def _start(self, seed):
        """Nothing sent yet; the first block drawn from ``seed``."""
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self.delays, self.loss_draws = self._draw(self._rng, 0)
        self._packets: list[Packet] = []
        self._send_steps: list[int] = []
        self._pending = None  # fills in the packets of a compiled run on first read
        self._in_flight: dict[int, list[Packet]] = {}
        self._run_of_losses = 0

    def reseeded(self, seed) -> Link:
        """A fresh link like this one (models, cap, bounds, block, name) drawing from ``seed``:
        what ``Link(...)`` with the same arguments and that seed builds, without checking them
        again (a batch builds two per seed).

        Examples
        --------
        >>> a = Link(UniformDelay(1, 9), NoLoss(), 0, horizon=50, seed=1)
        >>> b = Link(UniformDelay(1, 9), NoLoss(), 0, horizon=50, seed=2)
        >>> bool((a.reseeded(2).delays == b.delays).all())
        True
        """
        other = copy.copy(self)
        other._start(seed)
        return other

    @property
    def max_delay(self):
        """The longest transmission delay the delay model can draw (samples)."""
        return int(self._models[0].bounds[1])

    def blocks(self, seed=None):
        """The link's draws, block after block: (delays, loss draws) of ``block`` send
        instants each (delays first, then losses, per block), from a new generator on the
        link's seed, so every iterator sees the same realisation; or on ``seed``, the draws
        of ``self.reseeded(seed)``."""
        rng = np.random.default_rng(self._seed if seed is None else seed)
        start = 0
        while True:
            yield self._draw(rng, start)
            start += self.block

    def _draw(self, rng, start):
        delay, loss = self._models
        return delay.sample(rng, self.block, start), loss.sample(rng, self.block, start)

    def _extend(self, count):
        """Draw blocks of send instants until ``count`` are drawn."""
        while len(self.delays) < count:
            delays, loss = self._draw(self._rng, len(self.delays))
            self.delays = np.concatenate([self.delays, delays])
            self.loss_draws = np.concatenate([self.loss_draws, loss])

    def draws(self, steps):
        """(delays, loss draws) of the first ``steps`` send instants, drawn now if needed."""
        self._extend(steps)
        return self.delays[:steps], self.loss_draws[:steps]

    @property
    def packets(self) -> list[Packet]:
        """Every packet sent so far, in send order. After a compiled run they are built from
        its send logs when first read (:func:`etpc.simulate.closed_loop`)."""
        self._settle()
        return self._packets

    def _settle(self):
        """Build a deferred run's packets (and its send steps) now."""
        if self._pending is not None:
            fill, self._pending = self._pending, None
            fill()

    def defer_packets(self, fill) -> None:
        """Have ``fill()`` append the rest of this run's packets when they are first read."""
        self._pending = fill

    @property
    def transmissions(self):
        return len(self.packets)

    @property
    def lost(self):
        return sum(p.lost for p in self.packets)

    @property
    def disorder(self):
        """Packets discarded on arrival because a newer one was already there (Assumption 2)."""
        return sum(p.discarded for p in self.packets)

    def send(self, k, payload):
        """Send ``payload`` with timestamp ``k``; returns the :class:`Packet`."""
        self._extend(k + 1)
        lost = bool(kn.loss_capped(bool(self.loss_draws[k]), self._run_of_losses,
                                   self.max_consecutive_losses))
        self._run_of_losses = self._run_of_losses + 1 if lost else 0
        pkt = Packet(k, payload, None if lost else k + int(self.delays[k]))
        self._packets.append(pkt)
        self._send_steps.append(k)
        if not lost:
            self._in_flight.setdefault(pkt.arrival, []).append(pkt)
        return pkt

    def deliver(self, k):
        """Packets arriving at step ``k``, oldest timestamp first."""
        return self._in_flight.pop(k, [])

    def bound_violated(self, k, timestamp):
        """True when no delay in the declared [h_1, h_2] explains the buffer's value at ``k``.

        ``timestamp`` is the buffer's (None before the first packet). The sender held that
        value until its next send, so a violation is a delay below h_1 or a newer packet sent
        by k − h_2 that has not arrived (rule (5), :func:`etpc.kernel.violates`).
        """
        h1, h2 = self.bounds
        self._settle()
        sends = np.asarray(self._send_steps, dtype=np.int64)
        upto = np.searchsorted(sends, k - h2, side="right")
        last = int(sends[upto - 1]) if upto else -1
        return bool(kn.violates(int(k), -1 if timestamp is None else int(timestamp), h1, h2,
                                last))
