"""Vectorised closed loop: many seeds of one linear scenario advanced together.

:func:`simulate_batch` runs the loop of :mod:`etpc.simulate` for a batch of seeds at once, with
the seed as the leading axis of every state array and boolean masks where the scalar loop
branches (trigger fired, packet lost, packet arrived, buffer still empty, run stopped). It is
the same loop, event for event:

* the plant, controller matrices, triggers and links are those :func:`etpc.runner.build_run`
  builds; every seed's links and ω_u come from :func:`etpc.runner.links_from` and
  :func:`etpc.runner.unknown_disturbance`, so delays and losses are drawn per send instant with
  the same random calls as the scalar run of that seed;
* the ESO update (14), (16), (17) uses the controller's :class:`~etpc.gain_schedule.GainSchedule`
  rows [Z_d, 𝒜^d ℒ, U_d, V_d], picked per seed by d = min(k − T, h_2^SC), and 𝒜 alone while the
  buffer is empty;
* receiver buffers keep the newest timestamp (Assumption 2); disorder, losses and the
  bound-violation rule of :meth:`etpc.network.Link.bound_violated` are evaluated per seed.

Only ``oracle`` applied inputs are batched: with ``acknowledged`` each seed's controller
rebuilds Ω_k from its own acknowledgements, and :func:`simulate_seeds` runs the scalar loop
instead (see :func:`batch_unsupported`). Results equal the scalar simulator's per seed up to
floating-point rounding (the products are summed in another order, ~1e-15 relative). Every
product is an ``einsum`` over the seed axis, so a seed's results do not depend on which other
seeds share its batch, nor on the batch size (BLAS kernels would make them depend on both).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .runner import build_run, links_from, simulate_scenario, unknown_disturbance
from .simulate import LinearPlant, SimResult, summarize

__all__ = ["LinkStats", "with_seed", "batch_unsupported", "simulate_batch", "simulate_seeds"]


@dataclass(frozen=True)
class LinkStats:
    """The per-seed tallies of one link that :func:`etpc.simulate.summarize` reads."""

    name: str
    bounds: tuple
    transmissions: int
    lost: int
    disorder: int


def with_seed(scn, seed):
    """The validated scenario ``scn`` with ``run.seed = seed`` (a shallow copy)."""
    return {**scn, "run": {**scn["run"], "seed": int(seed)}}


def batch_unsupported(scn):
    """Why ``scn`` cannot be batched (a short reason), or None when it can."""
    if scn["controller"]["applied_inputs"] != "oracle":
        return 'controller.applied_inputs = "acknowledged" rebuilds Ω_k per seed'
    return None


def _fires(value, held, trigger, first):
    """Relative trigger (9)/(19) for every seed: a bool mask (first sample: all fire)."""
    if first or trigger.sigma == 0:
        return np.ones(len(value), dtype=bool)
    e = value - held
    om = trigger.omega
    if trigger.dim == 1:
        w = om[0, 0]
        return ((e * w) * e)[:, 0] > trigger.sigma * ((value * w) * value)[:, 0]
    return (np.einsum("bi,ij,bj->b", e, om, e)
            > trigger.sigma * np.einsum("bi,ij,bj->b", value, om, value))


def _zeros(shape, dtype=float):
    """Zeros written now: the loop then fills rows of memory that is already mapped (a first
    touch per page inside the loop costs more than the whole fill)."""
    out = np.empty(shape, dtype)
    out.fill(0)
    return out


class _BatchLink:
    """One link for every seed: send, deliver into a newest-wins buffer, tally afterwards.

    Packets in flight live in rings of ``max delay + 1`` instants (a packet sent at T arrives
    by T + max delay, before its slot is reused), so a sample touches a few cache-resident rows;
    what is kept per instant (sent, lost, bound violated) is one byte per seed.
    """

    def __init__(self, links, steps, dim, keep_timestamps=False):
        self.bounds = links[0].bounds
        self.name = links[0].name
        self.cap = links[0].max_consecutive_losses
        # Seed-major (B, N): building it is a plain copy, and a sample reads only senders.
        self.delays = np.array([lk.delays for lk in links], dtype=np.int32)
        # Losses need a draw and a cap N >= 1 (Link.send); without both, skip the bookkeeping.
        self.lossy = self.cap > 0 and any(lk.loss_draws.any() for lk in links)
        if self.lossy:
            self.loss_draws = np.array([lk.loss_draws for lk in links]).T.copy()
        batch = len(links)
        self.steps, self.batch, self.dim = steps, batch, dim
        self.ring = int(self.delays.max(initial=0)) + 1
        self.arriving = np.full((self.ring, batch), -1, dtype=np.int64)  # newest timestamp
        self.flat_arriving = self.arriving.reshape(-1)
        # Packet contents: the payload and, last, the sender's count of sends so far (this one
        # included), which is what the bound-violation rule needs from the sender.
        self.payloads = np.zeros((self.ring, batch, dim + 1))
        self.flat_payloads = self.payloads.reshape(self.ring * batch, dim + 1)
        self.count = np.zeros(batch)
        self.counts = np.zeros((self.bounds[1] + 1, batch))   # the sender's, k−h2..k
        self.run_of_losses = np.zeros(batch, dtype=np.int64)
        self.timestamp = np.full(batch, -1, dtype=np.int64)
        self.packet = np.zeros((batch, dim + 1))
        self.sent = _zeros((steps, batch), bool)
        self.lost = _zeros((steps, batch), bool)
        self.violated = _zeros((steps, batch), bool)
        self.timestamps = _zeros((steps, batch), np.int64) if keep_timestamps else None

    def send(self, k, fired, value):
        """:meth:`etpc.network.Link.send` of ``value`` for the seeds where ``fired``."""
        if self.lossy:
            lost = fired & self.loss_draws[k] & (self.run_of_losses < self.cap)
            self.run_of_losses = np.where(fired, np.where(lost, self.run_of_losses + 1, 0),
                                          self.run_of_losses)
            self.lost[k] = lost
            ok = np.flatnonzero(fired & ~lost)
        else:
            ok = np.flatnonzero(fired)
        # Sends come in time order: the last timestamp written at a slot is the newest.
        slots = (self.delays.take(ok * self.steps + k) + k) % self.ring
        self.flat_arriving[slots * self.batch + ok] = k
        self.count += fired
        self.counts[k % len(self.counts)] = self.count
        slot = self.payloads[k % self.ring]
        slot[:, :self.dim] = value
        slot[:, self.dim] = self.count
        self.sent[k] = fired

    def deliver(self, k):
        """Buffer (timestamps, payloads) after the arrivals at k; timestamp -1: none yet.

        Also records :meth:`etpc.network.Link.bound_violated` at k: with T in the buffer, a
        delay below h_1 (T > k − h_1), or some send s with T < s <= k − h_2, i.e. the sender
        had sent more packets by k − h_2 than by T.
        """
        slot = k % self.ring
        arrived = self.arriving[slot]
        newer = np.flatnonzero(arrived > self.timestamp)
        self.packet[newer] = self.flat_payloads.take(
            (arrived.take(newer) % self.ring) * self.batch + newer, axis=0)
        T = np.maximum(self.timestamp, arrived)
        self.timestamp = T
        self.arriving[slot] = -1
        h1, h2 = self.bounds
        if k >= h2:
            np.greater(self.counts[(k - h2) % len(self.counts)], self.packet[:, self.dim],
                       out=self.violated[k])
        if h1 > 0:
            self.violated[k] |= (T >= 0) & (T > k - h1)
        if self.timestamps is not None:
            self.timestamps[k] = T
        return T, self.packet[:, :self.dim]

    def delays_measured(self):
        """d_k = k − T per instant and seed, -1 before the first packet (the log's d_sc/d_ca)."""
        T = self.timestamps
        return np.where(T >= 0, np.arange(len(T))[:, None] - T, -1)

    def stats(self, k_done):
        """One :class:`LinkStats` per seed, counting the first ``k_done[b]`` samples."""
        instants = np.arange(self.steps, dtype=np.int32)[:, None]
        ran = instants < k_done[None, :]
        sent = (self.sent & ran).sum(axis=0)
        lost = (self.lost & ran).sum(axis=0)
        # A packet is discarded when a later one arrived strictly before it (same-instant
        # arrivals are taken oldest first, Assumption 2), if it arrived while the run ran.
        never = np.iinfo(np.int32).max
        arrival = np.where(self.sent & ~self.lost, instants + self.delays.T, never)
        later_first = np.full_like(arrival, never)
        later_first[:-1] = np.minimum.accumulate(arrival[:0:-1], axis=0)[::-1]
        discarded = (later_first < arrival) & (arrival < k_done[None, :])
        disorder = discarded.sum(axis=0)
        return [LinkStats(self.name, self.bounds, int(s), int(lo), int(d))
                for s, lo, d in zip(sent, lost, disorder)]


class _BatchESO:
    """The ESO update (14), (16), (17) of one controller for every seed: one gathered product.

    The operand of sample k is [window, ẑ_k, ỹ, u_k], where the window holds [u_j, ū_j] for
    j = k−W..k−1 (oldest first, zeros before 0). Row d <= h_2^SC of the table holds the
    controller's :class:`~etpc.gain_schedule.GainSchedule` blocks on it: U_d and V_d column
    blocks interleaved per instant, then Z_d, 𝒜^d ℒ and ℬ̃; row h_2 + 1 is [0, 𝒜, 0, ℬ̃], the
    prediction alone while a seed's buffer is still empty.

    The operand is a view sliding along a wider buffer, one instant per sample, so the window
    never moves: each sample writes the newest [u, ū] where ẑ_k was and the next ẑ, ỹ, u after
    it. Every ``_CHUNK`` samples the window is copied back to the buffer's start.
    """

    _CHUNK = 64

    def __init__(self, ctrl, batch):
        plant, sched = ctrl.plant, ctrl.schedule
        nz, m, p, W = plant.n + plant.r, plant.m, plant.p, ctrl.window
        self.h2 = ctrl.sc_bounds[1]
        count = self.h2 + 2
        window = np.zeros((count, nz, W, 2 * m))
        window[:-1, :, :, :m] = sched.U.reshape(count - 1, nz, W, m)
        window[:-1, :, :, m:] = sched.V.reshape(count - 1, nz, W, m)
        Z = np.concatenate([sched.Z, plant.A_aug[None]])
        AdL = np.concatenate([sched.AdL, np.zeros((1, nz, p))])
        B_z = np.broadcast_to(ctrl.B_tilde_aug, (count, nz, m))
        self.table = np.concatenate([window.reshape(count, nz, 2 * W * m), Z, AdL, B_z], axis=2)
        self.width = self.table.shape[2]
        self.m, self.win = m, 2 * W * m
        self.o_y, self.o_u = self.win + nz, self.win + nz + p
        self.buffer = np.zeros((batch, self.width + 2 * m * self._CHUNK))
        self.start = 0

    def index(self, k, T):
        """Table row of every seed: d = min(k − T, h_2^SC) (notes, section 6), or empty."""
        d = np.minimum(k - T, self.h2)
        d[T < 0] = self.h2 + 1
        return d

    def update(self, z, rows, y_tilde, u):
        """ẑ_{k+1} from ẑ_k, the table rows, the buffer's ỹ and u_k."""
        op = self.buffer[:, self.start:self.start + self.width]
        op[:, self.win:self.o_y] = z
        op[:, self.o_y:self.o_u] = y_tilde
        op[:, self.o_u:] = u
        return np.einsum("bij,bj->bi", self.table.take(rows, axis=0), op)

    def record(self, u, u_applied):
        """Append [u_k, ū_k] to the window and slide it by one instant."""
        if not self.win:
            return
        m, buf = self.m, self.buffer
        newest = self.start + self.win
        buf[:, newest:newest + m] = u
        buf[:, newest + m:newest + 2 * m] = u_applied
        self.start += 2 * m
        if self.start + self.width > buf.shape[1]:
            buf[:, :self.win] = buf[:, self.start:self.start + self.win]
            self.start = 0


def _seed_inputs(scn, kind, seeds):
    """Parts of the first seed's run, every seed's (SC, CA) links, and w_k per seed (B, N, q)."""
    parts = build_run(with_seed(scn, seeds[0]), kind)
    ideal = kind == "delayfree"
    links = [(parts.sc_link, parts.ca_link)] + [links_from(with_seed(scn, s), ideal)
                                               for s in seeds[1:]]
    omega_u = np.array([parts.signals.omega_u]
                       + [unknown_disturbance(with_seed(scn, s), parts.plant)
                          for s in seeds[1:]])
    return parts, links, parts.signals.omega + omega_u


def simulate_batch(scn, kind, seeds, full_log=False):
    """Run ``kind`` of a linear scenario for every seed at once.

    Parameters
    ----------
    scn : dict
        Validated scenario (:func:`etpc.scenario.load_scenario`); its ``run.seed`` is ignored.
    kind : str
        Controller kind (one of :data:`etpc.controller.KINDS`).
    seeds : sequence of int
        ``run.seed`` of each run.
    full_log : bool
        Keep every column of :data:`etpc.simulate.LOG_COLUMNS` plus ``x`` and ``z_hat``;
        by default only what :func:`etpc.simulate.summarize` reads (``k``, ``y_s``, ``r``,
        ``sc_sent``, ``ca_sent``, ``violation_sc``, ``violation_ca``).

    Returns
    -------
    list of SimResult
        One per seed, in order, with the same summary as ``simulate_scenario`` of that seed.
        Logs are views into seed-major batch arrays; ``sc_link``/``ca_link`` are
        :class:`LinkStats`;
        ``controller`` is the (shared) controller that carries the gains.

    Raises
    ------
    ValueError
        When the scenario cannot be batched (:func:`batch_unsupported`) or cannot be built.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> scn = load_scenario("example1-varying", [("run.duration", "5")])
    >>> runs = simulate_batch(scn, "proposed", [0, 1, 2])
    >>> [r.summary["steps"] for r in runs]
    [50, 50, 50]
    """
    reason = batch_unsupported(scn)
    if reason is not None:
        raise ValueError(f"simulate_batch: cannot batch this scenario: {reason}")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: expected at least one seed")
    parts, links, w_all = _seed_inputs(scn, kind, seeds)
    plant, ctrl, signals = parts.plant, parts.controller, parts.signals
    sensor = parts.sensor_trigger
    steps, batch = signals.steps, len(seeds)
    n, m, p = plant.n, plant.m, plant.p
    sc = _BatchLink([lk[0] for lk in links], steps, p, full_log)
    ca = _BatchLink([lk[1] for lk in links], steps, m, full_log)
    eso = _BatchESO(ctrl, batch)
    ABF_t = np.vstack([plant.A.T, plant.B.T, plant.F.T])
    CCs_t = np.vstack([plant.C, plant.Cs]).T
    K_t = ctrl.K_aug.T
    ff = signals.r @ ctrl.N_r.T                                      # N_r r_k, (N, m)
    w_rows = np.ascontiguousarray(np.swapaxes(w_all, 0, 1))          # (N, B, q)
    bound = parts.divergence_bound

    xuw = np.zeros((batch, n + m + plant.q))   # [x_k, ū_k, w_k]: one product advances the plant
    xuw[:, :n] = parts.x0
    x = xuw[:, :n]
    z = np.tile(ctrl.z_hat, (batch, 1))
    y_held = np.zeros((batch, p))
    u_held = np.zeros((batch, m))
    log = {"y_s": _zeros((steps, batch, plant.ps))}
    if full_log:
        for key, dim in (("y", p), ("u_tilde", m), ("u", m), ("u_applied", m), ("x", n),
                         ("z_hat", n + plant.r)):
            log[key] = _zeros((steps, batch, dim))
    y_s_log = log["y_s"]
    k_done = np.full(batch, steps)
    stop_reason = [None] * batch
    running = np.ones(batch, dtype=bool)
    with np.errstate(all="ignore"):
        for k in range(steps):
            outputs = np.einsum("bi,ij->bj", x, CCs_t)
            y = outputs[:, :p]
            y_s_log[k] = outputs[:, p:]
            fired = _fires(y, y_held, sensor, k == 0)
            y_held = np.where(fired[:, None], y, y_held)
            sc.send(k, fired, y_held)
            T, y_tilde = sc.deliver(k)
            if full_log:
                log["z_hat"][k] = z
            u_tilde = np.einsum("bi,ij->bj", z, K_t) + ff[k]
            fired = _fires(u_tilde, u_held, ctrl.trigger, k == 0)
            u_held = np.where(fired[:, None], u_tilde, u_held)
            z = eso.update(z, eso.index(k, T), y_tilde, u_held)
            ca.send(k, fired, u_held)
            T_ca, u_applied = ca.deliver(k)
            eso.record(u_held, u_applied)
            if full_log:
                log["y"][k], log["u_tilde"][k], log["u"][k] = y, u_tilde, u_held
                log["u_applied"][k], log["x"][k] = u_applied, x
            xuw[:, n:n + m] = u_applied
            xuw[:, n + m:] = w_rows[k]
            x[:] = np.einsum("bi,ij->bj", xuw, ABF_t)
            # n max|x_i| bounds every norm LinearPlant.check may use, so only seeds past it can
            # stop; the plant's own check decides for them ("not <=" is also true for NaN).
            if not np.abs(x).max() * n <= bound:
                stopped = np.zeros(batch, dtype=bool)
                near = np.abs(x).max(axis=1) * n
                for b in np.flatnonzero(running & ~(near <= bound)):
                    why = LinearPlant(plant, x[b]).check(bound)
                    if why is not None:
                        stopped[b] = True
                        stop_reason[b] = f"t = {(k + 1) * plant.Ts:.2f} s: {why}"
                k_done[stopped] = k + 1
                running &= ~stopped
                if not running.any():
                    break
                # Seeds that stopped keep computing (masks are cheaper than compaction), on
                # zeros so that they stay finite.
                x[~running] = 0.0
                z[~running] = 0.0
    log["sc_sent"], log["ca_sent"] = sc.sent, ca.sent
    log["violation_sc"], log["violation_ca"] = sc.violated, ca.violated
    if full_log:
        log["d_sc"], log["d_ca"] = sc.delays_measured(), ca.delays_measured()
        log["w"] = w_rows
        log["t"] = np.arange(steps) * plant.Ts
    return _results(kind, log, signals.r, sc.stats(k_done), ca.stats(k_done), ctrl, k_done,
                    stop_reason, plant.Ts)


def _results(kind, log, r, sc_stats, ca_stats, ctrl, k_done, stop_reason, Ts):
    """One SimResult per seed: logs trimmed to the samples that ran, summaries by summarize."""
    # Seed-major copies: each run's log is then contiguous (summarize reads it many times).
    log = {key: (val if val.ndim == 1 else np.ascontiguousarray(np.swapaxes(val, 0, 1)))
           for key, val in log.items()}
    out = []
    for b, kd in enumerate(k_done):
        seed_log = {key: (val[:kd] if val.ndim == 1 else val[b, :kd]) for key, val in log.items()}
        seed_log["k"] = np.arange(kd)
        seed_log["r"] = r[:kd]
        res = SimResult(kind, seed_log, {}, sc_stats[b], ca_stats[b], ctrl, stop_reason[b])
        res.summary = summarize(res, Ts)
        out.append(res)
    return out


def simulate_seeds(scn, kind, seeds, full_log=False):
    """Runs of ``kind`` for every seed: batched when possible, else one scalar run per seed.

    Returns a list of :class:`~etpc.simulate.SimResult` (see :func:`simulate_batch`).
    """
    if batch_unsupported(scn) is None:
        return simulate_batch(scn, kind, seeds, full_log)
    return [simulate_scenario(with_seed(scn, s), kind) for s in seeds]
