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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .network import ReceiverBuffer

__all__ = ["LinearPlant", "Signals", "SimResult", "closed_loop", "summarize", "LOG_COLUMNS"]

LOG_COLUMNS = ("k", "t", "r", "y_s", "y", "u_tilde", "u", "u_applied", "d_sc", "d_ca",
               "sc_sent", "ca_sent", "w", "violation_sc", "violation_ca")


class LinearPlant:
    """The linear plant (1) as the loop sees it: ``output()`` then ``advance(u, w)``.

    Any object with this interface (``output``, ``advance``, ``state``, ``check``) can close
    the loop, which is how the test-bed puts MuJoCo in its place.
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
        if not np.isfinite(square):
            return "plant state is not finite"
        return f"plant state left the divergence bound {bound:g}"


@dataclass
class Signals:
    """Exogenous signals over the run, one row per sample.

    Attributes
    ----------
    r : ndarray (N, p_s)
        Set-point for y_s.
    omega : ndarray (N, q)
        Disturbance component with known dynamics (the exosystem's output ω_k).
    omega_u : ndarray (N, q)
        Unknown bounded component ω_{u,k}.
    """

    r: np.ndarray
    omega: np.ndarray
    omega_u: np.ndarray

    @property
    def steps(self):
        return len(self.r)


@dataclass
class SimResult:
    """Log, summary and links of one run."""

    kind: str
    log: dict
    summary: dict
    sc_link: object
    ca_link: object
    controller: object
    stop_reason: str | None = None


def _allocate(steps, plant):
    f = lambda dim: np.zeros((steps, dim))  # noqa: E731
    return {
        "k": np.arange(steps), "t": np.arange(steps) * plant.Ts,
        "r": f(plant.ps), "y_s": f(plant.ps), "y": f(plant.p), "u_tilde": f(plant.m),
        "u": f(plant.m), "u_applied": f(plant.m), "d_sc": np.full(steps, -1),
        "d_ca": np.full(steps, -1), "sc_sent": np.zeros(steps, bool),
        "ca_sent": np.zeros(steps, bool), "w": f(plant.q), "z_hat": f(plant.n + plant.r),
    }


def closed_loop(plant_sim, controller, sensor_trigger, sc_link, ca_link, signals,
                divergence_bound=1e3, observers=(), kind=None):
    """Run the loop of this module's docstring and return a :class:`SimResult`.

    Parameters
    ----------
    plant_sim : LinearPlant or compatible
        The plant (linear model or MuJoCo test-bed).
    controller : ETPController
    sensor_trigger : EventTrigger
        Trigger (19) at the sensor.
    sc_link, ca_link : Link
    signals : Signals
    divergence_bound : float
        The run stops (``stable = False``) when |x| exceeds it.
    observers : sequence
        Objects with ``on_sample(k, log)`` called after each sample and ``on_close(result)``
        called once at the end, even when the run is interrupted (recording, progress).
        An observer may also have ``on_start(**parts)``, called once before the first sample
        with the keywords ``plant_sim``, ``controller``, ``sc_link``, ``ca_link`` and
        ``signals`` (a recorder reads the links' packets and the plant's telemetry from them);
        observers only read these objects, they never change them.
    kind : str, optional
        Label of the run (default: the controller's kind).
    """
    plant = controller.plant
    steps = signals.steps
    log = _allocate(steps, plant)
    x_log = np.zeros((steps, np.size(plant_sim.state)))
    log["x"] = x_log
    r_all, w_all = signals.r, signals.omega + signals.omega_u
    log["r"][:] = r_all
    log["w"][:] = w_all
    sc_buf, ca_buf = ReceiverBuffer(), ReceiverBuffer()
    u_zero = np.zeros(plant.m)
    needs_applied = controller.needs_applied
    stop_reason = None
    k_done = 0
    result = None
    try:
        for obs in observers:
            on_start = getattr(obs, "on_start", None)
            if on_start is not None:
                on_start(plant_sim=plant_sim, controller=controller, sc_link=sc_link,
                         ca_link=ca_link, signals=signals)
        for k in range(steps):
            y, y_s = plant_sim.output()
            x_log[k] = plant_sim.state
            y_held, sc_fired = sensor_trigger.update(y)
            if sc_fired:
                sc_link.send(k, (y_held, ca_buf.timestamp))
            sc_buf.receive(sc_link.deliver(k), k)
            T = sc_buf.timestamp
            log["z_hat"][k] = controller.z_hat
            if T is None:
                u_tilde, u, ca_fired = controller.step(k, None, None, r_all[k])
            else:
                y_tilde, ack = sc_buf.payload
                u_tilde, u, ca_fired = controller.step(k, T, y_tilde, r_all[k], ack)
            if ca_fired:
                ca_link.send(k, u)
            ca_buf.receive(ca_link.deliver(k), k)
            u_applied = u_zero if ca_buf.timestamp is None else ca_buf.payload
            if needs_applied:
                controller.record_applied(k, u_applied)
            log["y_s"][k] = y_s
            log["y"][k] = y
            log["u_tilde"][k] = u_tilde
            log["u"][k] = u
            log["u_applied"][k] = u_applied
            log["sc_sent"][k] = sc_fired
            log["ca_sent"][k] = ca_fired
            log["d_sc"][k] = -1 if T is None else k - T
            log["d_ca"][k] = -1 if ca_buf.timestamp is None else k - ca_buf.timestamp
            k_done = k + 1
            for obs in observers:
                obs.on_sample(k, log)
            plant_sim.advance(u_applied, w_all[k])
            stop_reason = plant_sim.check(divergence_bound)
            if stop_reason is not None:
                stop_reason = f"t = {(k + 1) * plant.Ts:.2f} s: {stop_reason}"
                break
    finally:
        trimmed = {key: val[:k_done] for key, val in log.items()}
        _derive(trimmed, sc_link, ca_link)
        result = SimResult(kind or controller.kind, trimmed, {}, sc_link, ca_link, controller,
                           stop_reason)
        result.summary = summarize(result, plant.Ts)
        for obs in observers:
            obs.on_close(result)
    return result


def _derive(log, sc_link, ca_link):
    """Columns computed once after the loop: the delay-bound violations of each link."""
    k = log["k"]
    for name, link in (("sc", sc_link), ("ca", ca_link)):
        d = log[f"d_{name}"]
        log[f"violation_{name}"] = link.bound_violations(k, np.where(d >= 0, k - d, -1))


def summarize(result, Ts, settle_window=3.0):
    """Summary fields of one run (the keys of ``etpc simulate --json``).

    ``iae`` = Σ|y_s − r| T_s; ``steady_state_error`` = mean |y_s − r| over the last
    ``settle_window`` seconds; rates are transmissions per sample on each link. The links need
    only ``bounds``, ``lost`` and ``disorder`` (a :class:`~etpc.network.Link` or the per-seed
    tallies of :mod:`etpc.batch`).
    """
    log = result.log
    steps = len(log["k"])
    err = np.abs(log["y_s"] - log["r"]).sum(axis=1) if steps else np.zeros(0)
    tail = max(1, int(round(settle_window / Ts)))
    finite = bool(np.all(np.isfinite(err)))
    ctrl = result.controller
    return {
        "controller": result.kind,
        "steps": steps,
        "duration": steps * Ts,
        "sc_rate": float(log["sc_sent"].mean()) if steps else 0.0,
        "ca_rate": float(log["ca_sent"].mean()) if steps else 0.0,
        "sc_transmissions": int(log["sc_sent"].sum()),
        "ca_transmissions": int(log["ca_sent"].sum()),
        "iae": float(err.sum() * Ts),
        "steady_state_error": float(err[-tail:].mean()) if steps else float("nan"),
        "max_abs_error": float(err.max()) if steps else float("nan"),
        "stable": result.stop_reason is None and finite,
        "stop_reason": result.stop_reason,
        "k_w": np.asarray(ctrl.k_w).tolist(),
        "k_w_auto": bool(ctrl.k_w_auto),
        "delay_bound_violations": int(log["violation_sc"].sum() + log["violation_ca"].sum()),
        "sc_violations": int(log["violation_sc"].sum()),
        "ca_violations": int(log["violation_ca"].sum()),
        "sc_lost": int(result.sc_link.lost),
        "ca_lost": int(result.ca_link.lost),
        "sc_disorder": int(result.sc_link.disorder),
        "ca_disorder": int(result.ca_link.disorder),
        "sc_bounds": list(result.sc_link.bounds),
        "ca_bounds": list(result.ca_link.bounds),
    }
