"""The arrays the compiled loop works on (:mod:`etpc.kernel`), built from the public objects.

Everything random is drawn here with numpy from the links' seeds (delays and losses per send
instant, a block at a time: :meth:`etpc.network.Link.blocks`); the compiled code is then
deterministic. Each builder takes the objects of
B instances and returns one named tuple whose arrays have the instance as leading axis.
"""

from __future__ import annotations

import numpy as np

from . import kernel_types as kt
from . import network as nw

__all__ = ["ctrl_consts", "ctrl_state", "sensor_consts", "sensor_state", "link_state",
           "draw_streams", "next_draws", "log_arrays", "accumulators", "log_dict",
           "summary_fields", "STOP_REASONS"]

#: Messages of the stop codes of :func:`etpc.kernel.run_linear`.
STOP_REASONS = {1: "plant state is not finite", 2: "plant state left the divergence bound {:g}"}


def _f(a):
    return np.ascontiguousarray(a, dtype=np.float64)


def ctrl_consts(ctrl):
    """:class:`~etpc.kernel.Ctrl` of an :class:`~etpc.controller.ETPController`."""
    return kt.Ctrl(_f(ctrl.K_aug), _f(ctrl.N_r), _f(ctrl.plant.A_aug), _f(ctrl.B_tilde_aug),
                   _f(ctrl.schedule.Z), _f(ctrl.schedule.AdL), _f(ctrl._M), int(ctrl.window),
                   int(ctrl._hist_len), int(ctrl.sc_bounds[1]), int(ctrl.ca_bounds[1]),
                   ctrl.applied_inputs == "acknowledged", float(ctrl.trigger.sigma),
                   _f(ctrl.trigger.omega))


def ctrl_state(ctrl, batch):
    """A fresh :class:`~etpc.kernel.CtrlState` (ẑ = 0, nothing sent) for ``batch`` instances."""
    plant = ctrl.plant
    nz, m = plant.n + plant.r, plant.m
    return kt.CtrlState(np.zeros((batch, nz)), np.zeros((batch, m)), np.ones(batch, bool),
                        np.zeros((batch, 2 * ctrl._hist_len * 2 * m)),
                        np.full(batch, ctrl.ca_bounds[1], np.int64),
                        np.full(batch, -2, np.int64), np.zeros((batch, m)),
                        np.zeros((batch, nz)))


def sensor_consts(trigger):
    """:class:`~etpc.kernel.Sensor` of the sensor's :class:`~etpc.event_trigger.EventTrigger`."""
    return kt.Sensor(float(trigger.sigma), _f(trigger.omega))


def sensor_state(batch, p):
    return kt.SensorState(np.zeros((batch, p)), np.ones(batch, bool), np.zeros((batch, p + 1)))


def link_state(links, steps, dim, keep=False, span=None):
    """:class:`~etpc.kernel.LinkState` of B links (same bounds, cap and block): a sequence of
    :class:`~etpc.network.Link` s or a :class:`~etpc.network.Reseeded` batch, for a run of
    ``steps`` samples carrying payloads of ``dim`` numbers.

    The draws of the first ``span`` send instants (default ``steps``) are in place; a run
    longer than ``span`` moves on with :func:`next_draws`."""
    batch = len(links)
    span = steps if span is None else span
    if isinstance(links, nw.Reseeded):
        first, ring = links.link, links.link.max_delay + 1
        delays, loss = links.draws(span)
    else:
        first, ring = links[0], max(lk.max_delay for lk in links) + 1
        delays = np.stack([lk.draws(span)[0] for lk in links]).astype(nw.DELAY_DTYPE,
                                                                         copy=False)
        loss = np.stack([lk.draws(span)[1] for lk in links]).astype(bool, copy=False)
    h1, h2 = (int(h) for h in first.bounds)
    n_keep = steps if keep else 0
    return kt.LinkState(delays, loss, int(first.max_consecutive_losses), h1, h2,
                        np.zeros(batch, np.int64), np.full((batch, ring), -1, np.int64),
                        np.full((batch, ring), -1, np.int64), np.zeros((batch, ring), np.int64),
                        np.zeros((batch, ring, dim)),
                        np.full(batch, -1, np.int64), np.zeros((batch, dim)),
                        np.full(batch, -1, np.int64), np.full((batch, h2 + 1), -1, np.int64),
                        np.zeros((batch, 4), np.int64), np.zeros((batch, n_keep), bool),
                        np.zeros((batch, n_keep), bool), np.zeros((batch, n_keep), bool),
                        np.full((batch, n_keep), -1, np.int64))


def draw_streams(links):
    """Iterators over the blocks of draws of each link after its first (see :func:`next_draws`)."""
    streams = [lk.blocks() for lk in links]
    for stream in streams:
        next(stream)
    return streams


def next_draws(lk, streams):
    """Put the next block of each link's draws in ``lk`` (a :class:`~etpc.kernel.LinkState`
    whose span is the links' block)."""
    for b, stream in enumerate(streams):
        lk.delays[b], lk.loss[b] = next(stream)


def log_arrays(batch, steps, plant, n_state, keep):
    """:class:`~etpc.kernel.Log` of ``steps`` samples, or of none when not ``keep``."""
    N = steps if keep else 0
    f = lambda dim: np.zeros((batch, N, dim))  # noqa: E731
    return kt.Log(f(n_state), f(plant.p), f(plant.ps), f(plant.m), f(plant.m), f(plant.m),
                  f(plant.n + plant.r), np.full((batch, N), -1, np.int64),
                  np.full((batch, N), -1, np.int64), np.zeros((batch, N), bool),
                  np.zeros((batch, N), bool), np.zeros((batch, N), bool),
                  np.zeros((batch, N), bool))


def accumulators(batch, tail):
    """:class:`~etpc.kernel.Acc` with a window of ``tail`` samples for the steady-state error."""
    return kt.Acc(np.zeros(batch), np.zeros((batch, tail)), np.full(batch, -np.inf),
                  np.ones(batch, bool), np.zeros(batch, np.int64), np.zeros(batch, np.int64))


def log_dict(lg, b, k_done, Ts, r, w):
    """Instance b's log as the columns of :data:`etpc.simulate.LOG_COLUMNS` (plus x, z_hat)."""
    out = {name: getattr(lg, name)[b, :k_done] for name in lg._fields}
    out["k"] = np.arange(k_done)
    out["t"] = np.arange(k_done) * Ts
    out["r"] = r[:k_done]
    out["w"] = w[:k_done]
    return out


def summary_fields(acc, sc, ca, b, Ts):
    """The figures of instance b that the accumulators and link tallies give (see
    :func:`etpc.simulate.summary`)."""
    steps = int(acc.k_done[b])
    tail = acc.tail.shape[1]
    count = min(tail, steps)
    last = acc.tail[b, (steps - count + np.arange(count)) % tail]  # oldest first
    out = {"steps": steps, "duration": steps * Ts,
           "iae": float(acc.err_sum[b] * Ts),
           "steady_state_error": float(np.mean(last)) if steps else float("nan"),
           "max_abs_error": float(acc.max_err[b]) if steps else float("nan"),
           "finite": bool(acc.finite[b])}
    for name, lk in (("sc", sc), ("ca", ca)):
        sent, lost, disorder, violations = (int(v) for v in lk.counts[b])
        out.update({f"{name}_rate": sent / steps if steps else 0.0,
                    f"{name}_transmissions": sent, f"{name}_lost": lost,
                    f"{name}_disorder": disorder, f"{name}_violations": violations,
                    f"{name}_bounds": [lk.h1, lk.h2]})
    return out
