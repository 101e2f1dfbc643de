"""The closed loop over the two links, one plain loop, and its per-sample log and summary.

Order of events inside sample k (the same for the linear plant and the MuJoCo test-bed):

1. the plant presents x_k; the sensor samples y_k (``plant.output()``);
2. the sensor trigger (19) decides; if it fires, an SC packet (k, ỹ_k, ack) is sent, where
   ack is the timestamp of the control packet the actuator applied over [k−1, k);
3. the SC link delivers every packet due at k; the controller's buffer keeps the newest;
4. the controller computes ũ_k (10), decides (8)-(9), sends a CA packet if it fired, and
   updates its ESO (14) with ỹ_{k−d}, d = min(k − T, h_2^SC);
5. the CA link delivers every packet due at k; the actuator applies the newest payload ū_k
   (zero before the first packet) and, in ``oracle`` mode, the controller is told ū_k;
6. the plant advances with ū_k and w_k = ω_k + ω_{u,k} held over the sample (ZOH).

A run stops early when the plant state is no longer finite or leaves ``divergence_bound``.

Events 2-5 are :func:`etpc.kernel.sample`, compiled, the same code for every run: the linear
plant advances inside the compiled loop (:func:`etpc.kernel.run_linear`), a plant with a
compiled ``run_samples`` (the MuJoCo test-bed) in its own, any other plant object through
``output()``/``advance()`` from Python. Per-sample logs are kept only when asked for
(``keep_log``); the summary comes from accumulators, so memory does not grow with the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _aot
from . import kernel_state as ks
from ._jit import kernel as kn
from .network import Packet, Reseeded

__all__ = ["LinearPlant", "Signals", "SimResult", "LinkStats", "closed_loop", "run_batch",
           "prepare_run", "result_of", "summary", "result_of_log", "LOG_COLUMNS"]

LOG_COLUMNS = ("k", "t", "r", "y_s", "y", "u_tilde", "u", "u_applied", "d_sc", "d_ca",
               "sc_sent", "ca_sent", "w", "violation_sc", "violation_ca")
_CHUNK = 512  # samples run between two rounds of observer calls
SETTLE_WINDOW = 3.0  # s: the steady-state error is the mean |y_s − r| over the last 3 s


class LinearPlant:
    """The linear plant (1) as the loop sees it: ``output()`` then ``advance(u, w)``.

    Any object with this interface (``output``, ``advance``, ``state``, ``check``) can close
    the loop, which is how the test-bed puts MuJoCo in its place. In :func:`closed_loop` the
    linear plant itself advances inside the compiled loop; these methods serve other callers.
    """

    def __init__(self, plant, x0):
        self.plant = plant
        self.state = np.array(x0, dtype=float).reshape(plant.n)

    def output(self):
        """(y_k, y_s,k): measured and controlled outputs."""
        x = self.state
        return self.plant.C @ x, self.plant.Cs @ x

    def advance(self, u_applied, w):
        p = self.plant
        self.state = p.A @ self.state + p.B @ u_applied + p.F @ w

    def check(self, bound):
        """None while the state is finite and its Euclidean norm is inside ``bound``."""
        square = self.state.dot(self.state)
        if square <= bound * bound:  # False for NaN as well: one comparison per sample
            return None
        return ks.STOP_REASONS[1 if not np.isfinite(square) else 2].format(bound)


class Signals:
    """Exogenous signals over the run, one row per sample: given whole, or by window.

    Parameters
    ----------
    r : ndarray (N, p_s)
        Set-point for y_s.
    omega : ndarray (N, q)
        Disturbance component with known dynamics (the exosystem's output ω_k).
    omega_u : ndarray (N, q)
        Unknown bounded component ω_{u,k}.

    A run that keeps only its summary reads the signals a window at a time
    (:meth:`window`), so signals made by :meth:`streamed` are never held whole unless one of
    ``r``, ``omega``, ``omega_u`` is read.

    Examples
    --------
    >>> import numpy as np
    >>> sig = Signals.streamed(4, lambda k0, k1: (np.arange(k0, k1)[:, None] * 1.0,) * 3)
    >>> sig.steps, sig.window(2, 4)[0].ravel().tolist(), sig.r.ravel().tolist()
    (4, [2.0, 3.0], [0.0, 1.0, 2.0, 3.0])
    """

    def __init__(self, r, omega, omega_u):
        self._whole = (r, omega, omega_u)
        self.steps = len(r)
        self._window = None

    @classmethod
    def streamed(cls, steps, window):
        """Signals of ``steps`` samples made on demand: ``window(k0, k1)`` returns
        (r, omega, omega_u) of samples k0..k1−1 (the same rows whatever the windows)."""
        out = cls.__new__(cls)
        out.steps, out._window, out._whole = int(steps), window, None
        return out

    def window(self, k0, k1):
        """(r, omega, omega_u) of samples k0..k1−1."""
        if self._window is None:
            return tuple(a[k0:k1] for a in self._whole)
        return self._window(k0, k1)

    def _all(self):
        if self._whole is None:
            self._whole = self._window(0, self.steps)
        return self._whole

    @property
    def r(self):
        return self._all()[0]

    @property
    def omega(self):
        return self._all()[1]

    @property
    def omega_u(self):
        return self._all()[2]


@dataclass(frozen=True)
class LinkStats:
    """The tallies of one link over a run (what the summary reports)."""

    name: str
    bounds: tuple
    transmissions: int
    lost: int
    disorder: int


@dataclass
class SimResult:
    """Log, summary and links of one run.

    ``log`` is empty unless it was kept; then ``sc_link``/``ca_link`` are the run's
    :class:`~etpc.network.Link` s with their packets, else :class:`LinkStats`.
    """

    kind: str
    log: dict
    summary: dict
    sc_link: object
    ca_link: object
    controller: object
    stop_reason: str | None = None


@dataclass
class _Run:
    """The kernel's tuples for B instances of one controller (see :func:`run_batch`)."""

    c: tuple
    cs: tuple
    sen: tuple
    ss: tuple
    sc: tuple
    ca: tuple
    lg: tuple
    acc: tuple

    def args(self):
        return (self.c, self.cs, self.sen, self.ss, self.sc, self.ca, self.lg, self.acc)


def prepare_run(controller, sensor_trigger, sc_links, ca_links, steps, n_state, keep_log,
                ctrl_state=None, span=None):
    """The kernel's tuples for B = ``len(sc_links)`` instances of ``controller`` (a fresh state
    unless ``ctrl_state`` is given), for plants with ``n_state`` states; the links' draws of
    the first ``span`` samples (default: all) are in place."""
    plant = controller.plant
    batch = len(sc_links)
    tail = max(1, int(round(SETTLE_WINDOW / plant.Ts)))
    return _Run(controller.consts,
                ks.ctrl_state(controller, batch) if ctrl_state is None else ctrl_state,
                ks.sensor_consts(sensor_trigger), ks.sensor_state(batch, plant.p),
                ks.link_state(sc_links, steps, plant.p + 1, keep_log, span),
                ks.link_state(ca_links, steps, plant.m, keep_log, span),
                ks.log_arrays(batch, steps, plant, n_state, keep_log),
                ks.accumulators(batch, tail))


def summary(kind, run, b, Ts, controller, stop_reason):
    """Summary fields of instance b of a run (the keys of ``etpc simulate --json``).

    ``iae`` = Σ|y_s − r| T_s; ``steady_state_error`` = mean |y_s − r| over the last
    ``SETTLE_WINDOW`` seconds; rates are transmissions per sample on each link.
    """
    f = ks.summary_fields(run.acc, run.sc, run.ca, b, Ts)
    return {
        "controller": kind,
        "steps": f["steps"],
        "duration": f["duration"],
        "sc_rate": f["sc_rate"],
        "ca_rate": f["ca_rate"],
        "sc_transmissions": f["sc_transmissions"],
        "ca_transmissions": f["ca_transmissions"],
        "iae": f["iae"],
        "steady_state_error": f["steady_state_error"],
        "max_abs_error": f["max_abs_error"],
        "stable": stop_reason is None and f["finite"],
        "stop_reason": stop_reason,
        "k_w": np.asarray(controller.k_w).tolist(),
        "k_w_auto": bool(controller.k_w_auto),
        "k_w_condition": controller.k_w_condition,
        "delay_bound_violations": f["sc_violations"] + f["ca_violations"],
        "sc_violations": f["sc_violations"],
        "ca_violations": f["ca_violations"],
        "sc_lost": f["sc_lost"],
        "ca_lost": f["ca_lost"],
        "sc_disorder": f["sc_disorder"],
        "ca_disorder": f["ca_disorder"],
        "sc_bounds": f["sc_bounds"],
        "ca_bounds": f["ca_bounds"],
    }


def result_of_log(kind: str, log: dict, sc_link, ca_link, controller,
                  stop_reason: str | None) -> SimResult:
    """The :class:`SimResult` of a run whose samples ran outside the compiled loop (real time).

    Its summary comes from the same accumulators and link tallies as every offline run's:
    the sends of ``log["sc_sent"]``/``log["ca_sent"]`` go through the kernel's link rules on
    ``sc_link``/``ca_link`` (whose delays and losses must be the ones the packets met: the
    run's trace) and ``log["y_s"]``, ``log["r"]`` through its accumulators. So a run that an
    offline run reproduces sample for sample gets that run's summary, bit for bit.

    Parameters
    ----------
    kind : str
    log : dict
        At least ``k``, ``y``, ``y_s``, ``r``, ``u``, ``sc_sent`` and ``ca_sent``; the bound
        rule (5) fills ``violation_sc`` and ``violation_ca``.
    sc_link, ca_link : Link
        Fresh links of the run's trace; they get the run's packets.
    controller : ETPController
    stop_reason : str or None

    Returns
    -------
    SimResult

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import links_from, simulate_scenario
    >>> scn = load_scenario("example2", [("run.duration", "2")])
    >>> res = simulate_scenario(scn, "proposed")
    >>> again = result_of_log("proposed", dict(res.log), *links_from(scn), res.controller, None)
    >>> again.summary == res.summary
    True
    """
    plant = controller.plant
    steps = len(log["k"])
    tail = max(1, int(round(SETTLE_WINDOW / plant.Ts)))
    run = _Run(controller.consts, None, None, None,
               ks.link_state([sc_link], steps, plant.p + 1, True),
               ks.link_state([ca_link], steps, plant.m, True),
               ks.log_arrays(1, steps, plant, 0, True), ks.accumulators(1, tail))
    kn.account_log(run.sc, run.ca, run.lg, run.acc, 0, np.asarray(log["sc_sent"], bool),
                   np.asarray(log["ca_sent"], bool),
                   np.ascontiguousarray(log["y_s"], dtype=float),
                   np.ascontiguousarray(log["r"], dtype=float))
    log["violation_sc"], log["violation_ca"] = run.lg.violation_sc[0], run.lg.violation_ca[0]
    mirrors = [_PacketMirror(sc_link, run.sc, np.asarray(log["y"], dtype=float)[None]),
               _PacketMirror(ca_link, run.ca, np.asarray(log["u"], dtype=float)[None])]
    for mirror in mirrors:
        mirror.upto(steps)
    return SimResult(kind, log, summary(kind, run, 0, plant.Ts, controller, stop_reason),
                     sc_link, ca_link, controller, stop_reason)


def result_of(kind, run, b, controller, signals_r, w, stop_reason, keep_log, sc_name, ca_name):
    """The :class:`SimResult` of instance b of a run (links as :class:`LinkStats`)."""
    Ts = controller.plant.Ts
    k_done = int(run.acc.k_done[b])
    log = ks.log_dict(run.lg, b, k_done, Ts, signals_r, w) if keep_log else {}
    stats = [LinkStats(name, (lk.h1, lk.h2), *(int(v) for v in lk.counts[b, :3]))
             for name, lk in ((sc_name, run.sc), (ca_name, run.ca))]
    return SimResult(kind, log, summary(kind, run, b, Ts, controller, stop_reason), *stats,
                     controller, stop_reason)


def run_batch(controller, sensor_trigger, sc_links, ca_links, x0, r, w, divergence_bound,
              kind=None, keep_log=False):
    """B runs of one controller on the linear plant, in the compiled loop.

    Parameters
    ----------
    controller : ETPController
        Shared by every instance (its constants; each instance gets a fresh state).
    sensor_trigger : EventTrigger
    sc_links, ca_links : sequence of Link, or Reseeded
        One pair per instance (same bounds and loss cap), drawn from each instance's seed.
    x0 : ndarray (B, n)
    r : ndarray (N, p_s)
        Set-point, common to all instances.
    w : ndarray (B, N, q) or (1, N, q)
        Disturbance ω_k + ω_{u,k} of each instance, or one for every instance.
    divergence_bound : float
    kind : str, optional
    keep_log : bool
        Keep every column of :data:`LOG_COLUMNS` (plus ``x``, ``z_hat``).

    Returns
    -------
    list of SimResult
        Instance b's equals the single run of its links, bit for bit (the same compiled code).
    """
    plant = controller.plant
    steps = len(r)
    x = np.array(x0, dtype=float).reshape(len(sc_links), plant.n)
    w = np.ascontiguousarray(w, dtype=float)
    r = np.ascontiguousarray(r, dtype=float)
    run = prepare_run(controller, sensor_trigger, sc_links, ca_links, steps, plant.n, keep_log)
    _aot.run_linear(*run.args(), plant.A, plant.B, plant.F, plant.C, plant.Cs, x, w, r,
                    float(divergence_bound), 0, steps, _scratch(plant))
    names = [_name(links) for links in (sc_links, ca_links)]
    return [result_of(kind or controller.kind, run, b, controller, r, w[min(b, len(w) - 1)],
                    _stop_reason(run, b, plant.Ts, divergence_bound), keep_log, *names)
            for b in range(len(sc_links))]


def _name(links):
    """The name of a batch's links ("sc" or "ca")."""
    return links.link.name if isinstance(links, Reseeded) else links[0].name


def _scratch(plant):
    return np.zeros((3, max(plant.n, plant.p, plant.ps)))


def _stop_reason(run, b, Ts, bound):
    code = int(run.acc.stop[b])
    if not code:
        return None
    return f"t = {int(run.acc.k_done[b]) * Ts:.2f} s: " + ks.STOP_REASONS[code].format(bound)


class _PacketMirror:
    """Packet objects on a :class:`~etpc.network.Link` from the kernel's per-send logs, so
    observers (the MCAP recorder) read ``link.packets`` as the run goes."""

    def __init__(self, link, lk, payload_log):
        self.link, self.lk, self.payload_log = link, lk, payload_log
        self.by_arrival = {}
        self.next = 0  # the first sample not mirrored yet

    def upto(self, k1):
        """The packets sent before k1 (not mirrored yet), and the receiver's verdict on each
        packet that arrived by k1 − 1 (discarded or not, its delay at the receiver)."""
        lk = self.lk
        k0, self.next = self.next, max(self.next, k1)
        for k in [k for k in range(k0, k1) if lk.sent[0, k]]:
            lost = bool(lk.lost[0, k])
            pkt = Packet(k, self.payload_log[0, k].copy(), None if lost else
                         k + int(lk.delays[0, k]))
            self.link._packets.append(pkt)
            self.link._send_steps.append(k)
            if not lost:
                self.by_arrival.setdefault(pkt.arrival, []).append(pkt)
        for arrival in [a for a in self.by_arrival if a < k1]:
            for pkt in self.by_arrival.pop(arrival):
                pkt.discarded = bool(lk.discarded[0, pkt.timestamp])
                pkt.delay_at_receiver = int(lk.dar[0, pkt.timestamp])


def closed_loop(plant_sim, controller, sensor_trigger, sc_link, ca_link, signals,
                divergence_bound=1e3, observers=(), kind=None, keep_log=True):
    """Run the loop of this module's docstring and return a :class:`SimResult`.

    Parameters
    ----------
    plant_sim : LinearPlant or compatible
        The plant (linear model, MuJoCo test-bed, or any object with ``output``, ``advance``,
        ``state`` and ``check``).
    controller : ETPController
        Its state advances with the run.
    sensor_trigger : EventTrigger
        Trigger (19) at the sensor.
    sc_link, ca_link : Link
    signals : Signals
    divergence_bound : float
        The run stops (``stable = False``) when |x| exceeds it.
    observers : sequence
        Objects with ``on_sample(k, log)`` called for each sample and ``on_close(result)``
        called once at the end, even when the run is interrupted (recording, progress).
        An observer may also have ``on_start(**parts)``, called once before the first sample
        with the keywords ``plant_sim``, ``controller``, ``sc_link``, ``ca_link`` and
        ``signals`` (a recorder reads the links' packets and the plant's telemetry from them);
        observers only read these objects, they never change them. On the linear plant,
        ``on_sample`` is called for each sample of a chunk of up to 512 once the chunk has
        run (the log rows and packets up to k are in place; an observer that raises ends the
        run at the end of its chunk); other plants call it as each sample is done, as do
        test-bed runs that observers watch. When every observer declares
        ``needs_log = False`` (a progress bar, a saver of the finished result), ``on_sample``
        is called once per chunk, with the chunk's last k.
    kind : str, optional
        Label of the run (default: the controller's kind).
    keep_log : bool
        Keep the per-sample log (``--log``, figures); it is also kept when an observer does
        not declare ``needs_log = False``.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import simulate_scenario
    >>> res = simulate_scenario(load_scenario("example2", [("run.duration", "1")]), "proposed")
    >>> res.summary["steps"], len(res.log["y_s"])
    (100, 100)
    """
    plant = controller.plant
    steps = signals.steps
    linear = type(plant_sim) is LinearPlant  # a subclass may override output or advance
    n_state = plant.n if linear else np.size(plant_sim.state)
    keep_log = keep_log or _watching(observers)
    # Without a log the linear loop streams: it holds one block of the links' draws and of
    # the signals at a time, so its memory does not grow with the duration.
    span = steps
    if linear and not keep_log and sc_link.block == ca_link.block:
        span = min(steps, sc_link.block)
    r, w = _inputs(signals, 0, span)
    run = prepare_run(controller, sensor_trigger, [sc_link], [ca_link], steps, n_state, keep_log,
                      controller.state, span)
    log = _live_log(run, r, w[0], plant.Ts) if keep_log else {}
    mirrors = ([_PacketMirror(sc_link, run.sc, run.lg.y), _PacketMirror(ca_link, run.ca, run.lg.u)]
               if keep_log else [])
    stop_reason = None
    result = None
    try:
        for obs in observers:
            on_start = getattr(obs, "on_start", None)
            if on_start is not None:
                on_start(plant_sim=plant_sim, controller=controller, sc_link=sc_link,
                         ca_link=ca_link, signals=signals)
        if linear:
            stop_reason = _run_linear(run, plant_sim, plant, signals, (sc_link, ca_link), w, r,
                                      divergence_bound, observers, mirrors, log)
        else:
            stop_reason = _run_external(run, plant_sim, plant, w, r, divergence_bound,
                                        observers, mirrors, log)
    finally:
        result = result_of(kind or controller.kind, run, 0, controller, r, w[0], stop_reason,
                         keep_log, sc_link.name, ca_link.name)
        if keep_log:  # the links' packets, as the Link API has them, built when first read
            done = int(run.acc.k_done[0])
            for link, mirror in zip((sc_link, ca_link), mirrors):
                link.defer_packets(lambda m=mirror: m.upto(done))
            result.sc_link, result.ca_link = sc_link, ca_link
        for obs in observers:
            obs.on_close(result)
    return result


def _inputs(signals, k0, k1):
    """(r, w) of samples k0..k1−1 as the compiled loop takes them: w = ω + ω_u, (1, N, q)."""
    r, omega, omega_u = signals.window(k0, k1)
    return (np.ascontiguousarray(r, dtype=float),
            np.ascontiguousarray((omega + omega_u)[None], dtype=float))


def _live_log(run, r, w, Ts):
    """The whole-run log arrays as a dict (observers read row k once sample k has run)."""
    return ks.log_dict(run.lg, 0, len(r), Ts, r, w)


def _watching(observers):
    """True when an observer reads the samples as they come (it does not declare
    ``needs_log = False``): the log is then kept and each sample reported."""
    return any(getattr(obs, "needs_log", True) for obs in observers)


def _notify(observers, mirrors, log, k0, k1):
    if not _watching(observers):
        # nobody reads the samples in between: observers that count (a progress bar) hear of
        # the span's last sample, and the packets wait until someone reads them
        for obs in observers if k1 > k0 else ():
            obs.on_sample(k1 - 1, log)
        return
    for k in range(k0, k1):
        for mirror in mirrors:
            mirror.upto(k + 1)
        for obs in observers:
            obs.on_sample(k, log)


def _run_linear(run, plant_sim, plant, signals, links, w, r, bound, observers, mirrors, log):
    """The linear loop in blocks of ``len(r)`` samples: before each block after the first,
    the links' next draws and the block's signals take the place of the last ones."""
    x = plant_sim.state.reshape(1, plant.n)
    plant_sim.state = x[0]  # the compiled loop advances the plant object's own state
    steps, span = signals.steps, len(r)
    streams = [ks.draw_streams([lk]) for lk in links] if span < steps else None
    scratch = _scratch(plant)
    # Observers see the samples of a chunk one by one once it has run: calling the compiled
    # loop sample by sample cost ten times the sample itself.
    chunk = _CHUNK if observers else span
    for start in range(0, steps, span):
        end = min(steps, start + span)
        if start:
            ks.next_draws(run.sc, streams[0])
            ks.next_draws(run.ca, streams[1])
            r[:end - start], w[:, :end - start] = _inputs(signals, start, end)
        for k0 in range(start, end, chunk):
            k1 = min(end, k0 + chunk)
            _aot.run_linear(*run.args(), plant.A, plant.B, plant.F, plant.C, plant.Cs, x, w,
                            r, float(bound), k0, k1, scratch)
            _notify(observers, mirrors, log, k0, int(run.acc.k_done[0]))
            if run.acc.stop[0]:
                return _stop_reason(run, 0, plant.Ts, bound)
    return None


def _run_external(run, plant_sim, plant, w, r, bound, observers, mirrors, log):
    """Plants advanced outside the kernel: compiled ``run_samples`` when the plant has one
    and nobody watches per sample, else ``output()``/``advance()`` sample by sample."""
    steps = len(r)
    fast = getattr(plant_sim, "run_samples", None)
    if fast is not None and not _watching(observers):
        chunk = _CHUNK if observers else steps
        for k0 in range(0, steps, chunk):
            why = fast(run.args(), w, r, bound, k0, min(steps, k0 + chunk))
            _notify(observers, mirrors, log, k0, int(run.acc.k_done[0]))
            if why is not None:
                return why
        return None
    lg = run.lg
    for k in range(steps):
        y, y_s = plant_sim.output()
        lg.x[0, k] = plant_sim.state
        kn.external_sample(*run.args(), 0, k, np.asarray(y, dtype=float),
                           np.asarray(y_s, dtype=float), r[k])
        _notify(observers, mirrors, log, k, k + 1)
        plant_sim.advance(run.ca.held[0].copy(), w[0, k])
        why = plant_sim.check(bound)
        if why is not None:
            return f"t = {(k + 1) * plant.Ts:.2f} s: {why}"
    return None
