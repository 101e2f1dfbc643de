"""A real-time run as a sample-level run: its delay/loss trace, its log, its exact replay.

Every receiver takes packets only at its sample instants, so each packet that arrived has a
whole-sample delay: the sample its receiver used it at minus its timestamp. A packet the shim
planned to deliver after the end keeps that delay (in flight, as an offline run has it); any
other packet that never reached its receiver (dropped by the shim's loss model or by the
kernel) is lost. :func:`trace_scenario` writes these as the ``trace`` delay and loss models of
:mod:`etpc.network`, with the run's declared bounds kept, so that the offline loop sees exactly
the packets each node saw, at the same samples. The replay then differs from the real-time run
only where the real-time run did something no sample-level run does: the plant's watchdog
replacing the command, or a node that stopped before the end.
"""

from __future__ import annotations

import copy

import numpy as np

from etpc.runner import links_from
from etpc.simulate import SimResult, result_of_log

__all__ = ["realtime_scenario", "link_trace", "planned_samples", "trace_scenario",
           "realtime_result", "link_stats", "percentiles_us"]


def realtime_scenario(scn: dict, kind: str) -> dict:
    """The scenario every node runs: one kind, applied inputs from acknowledgements.

    Raises
    ------
    ValueError
        For ``delayfree``: real time has no delay-free control link.
    """
    if kind == "delayfree":
        raise ValueError("controller.kind: delayfree cannot run in real time (a control packet "
                         "reaches the actuator at the earliest one sample after it is computed)")
    out = copy.deepcopy(scn)
    out["controller"]["kind"] = [kind]
    out["controller"]["applied_inputs"] = "acknowledged"
    return out


def link_trace(sent: np.ndarray, arrivals: np.ndarray, horizon: int, planned=None):
    """Per send instant: (delays, lost) of one link from its sender's and receiver's logs.

    Parameters
    ----------
    sent : ndarray of bool
        Whether the sender sent a packet at each sample it ran.
    arrivals : ndarray (rows, 4)
        Receiver's accepted packets: timestamp, send time, receive time, sample used at.
    horizon : int
        Samples of the scenario.
    planned : dict, optional
        Timestamp -> the sample the shim planned its delivery for. A packet that never arrived
        but was planned for ``horizon`` or later was still in flight at the end: it keeps that
        delay and is not lost, as an offline run counts it. Every other packet that never
        arrived is lost.

    Examples
    --------
    >>> d, lost = link_trace(np.array([True, True, False, True]),
    ...                      np.array([[0, 0, 0, 2], [3, 0, 0, 4]]), 5)
    >>> d.tolist(), lost.tolist()
    ([2, 0, 0, 1, 0], [False, True, False, False, False])
    >>> link_trace(np.array([True, True]), np.zeros((0, 4), int), 2, {1: 3})[1].tolist()
    [True, False]
    """
    delays = np.zeros(horizon, dtype=np.int64)
    lost = np.zeros(horizon, dtype=bool)
    sent_at = np.flatnonzero(sent[:horizon])
    lost[sent_at] = True
    for k, due in (planned or {}).items():
        if 0 <= k < horizon and due >= horizon and lost[k]:
            lost[k] = False
            delays[k] = due - k
    for k, _, _, used in arrivals:
        if 0 <= k < horizon and lost[k]:
            lost[k] = False
            delays[k] = used - k
    return delays, lost


def planned_samples(shim_records: np.ndarray, which: int) -> dict:
    """Timestamp -> the sample the shim planned delivery for (−1: dropped), on link ``which``
    (0: SC, 1: CA), from the shim's records (link, k, received, planned sample, ...).

    Examples
    --------
    >>> planned_samples(np.array([[0, 3, 0, 5, 0, 0], [1, 3, 0, -1, 0, 0]]), 1)
    {3: -1}
    """
    return {int(r[1]): int(r[3]) for r in shim_records if r[0] == which}


def _longest_run(lost_sent):
    run = best = 0
    for v in lost_sent:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def trace_scenario(rt_scn: dict, traces: dict, bounds: dict) -> dict:
    """The real-time run as a scenario: ``traces[link] = (delays, lost, sent)``.

    The declared bounds stay those of the run (so the controller is the same); the cap on
    consecutive losses is set to the longest run of lost packets, so that it never forces a
    packet through that did not arrive.
    """
    out = copy.deepcopy(rt_scn)
    for name, (delays, lost, sent) in traces.items():
        link = out["network"][name]
        link["delay"] = {"kind": "trace", "values": [int(v) for v in delays]}
        run = _longest_run(lost[np.flatnonzero(sent)])
        link["loss"] = {"kind": "trace", "lost": [bool(v) for v in lost]} if run else \
            {"kind": "none"}
        link["max_consecutive_losses"] = int(run)
        link["bounds"] = [int(b) for b in bounds[name]]
    out["description"] = (f"delay and loss trace of a real-time run of {rt_scn['name']} "
                          "(etpc testbed --realtime)")
    out["name"] = f"{rt_scn['name']}-trace"
    return out


def realtime_result(parts, trace_scn, plant_log, ctrl_log, ca_sent,
                    stop_reason) -> SimResult:
    """The log and summary of the real-time run, in the shape of :func:`closed_loop`'s.

    Samples the controller did not run (it died, or joined late) keep zeros and d = −1;
    ``ca_sent`` says which samples sent a control packet (from the shim's log when the
    controller left no report). Links, tallies and summary are those of
    :func:`etpc.simulate.result_of_log`: the links of the trace, fed the packets the nodes
    actually sent.
    """
    plant = parts.plant
    steps = len(plant_log["y"])
    log = {"k": np.arange(steps), "t": np.arange(steps) * plant.Ts,
           "r": parts.signals.r[:steps], "w": (parts.signals.omega + parts.signals.omega_u)[:steps]}
    for key in ("y_s", "y", "u_applied", "sc_sent", "x"):
        log[key] = plant_log[key]
    log["d_ca"] = np.where(plant_log["ca_ts"] >= 0, log["k"] - plant_log["ca_ts"], -1)
    log["ca_sent"] = np.zeros(steps, bool)
    n = min(steps, len(ca_sent))
    log["ca_sent"][:n] = ca_sent[:n]
    defaults = {"u_tilde": np.zeros((steps, plant.m)), "u": np.zeros((steps, plant.m)),
                "d_sc": np.full(steps, -1),
                "z_hat": np.zeros((steps, plant.n + plant.r))}
    for key, val in defaults.items():
        if ctrl_log is not None:
            n = min(steps, len(ctrl_log[key]))
            val[:n] = ctrl_log[key][:n]
        log[key] = val
    sc_link, ca_link = links_from(trace_scn)
    return result_of_log(parts.kind, log, sc_link, ca_link, parts.controller, stop_reason)


def link_stats(sent, arrivals, shim_records, which, dropped) -> dict:
    """Packets sent / delivered / lost / late / malformed / unaccounted on one link.

    ``late``: used at a later sample than the shim planned; ``lost``: dropped by the shim;
    ``unaccounted``: sent, neither dropped by the shim nor used (kernel drops, or in flight at
    the end); ``malformed``: datagrams the receiver rejected, by reason.
    """
    planned = planned_samples(shim_records, which)
    late = sum(1 for k, _, _, used in arrivals if planned.get(int(k), used) >= 0
               and used > planned.get(int(k), used))
    lost = sum(1 for due in planned.values() if due < 0)
    n_sent = int(np.sum(sent))
    return {"sent": n_sent, "delivered": int(len(arrivals)), "lost": lost, "late": int(late),
            "unaccounted": max(0, n_sent - int(len(arrivals)) - lost),
            "malformed": int(sum(dropped.values())), "malformed_by_reason": dict(dropped)}


def percentiles_us(values_ns) -> dict:
    """p50, p99 and max of nanosecond values, in µs (None when empty)."""
    v = np.asarray(values_ns, dtype=float)
    if v.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(v, 50) / 1e3), "p99": float(np.percentile(v, 99) / 1e3),
            "max": float(v.max() / 1e3)}

