"""The per-sample rules of the closed loop, compiled once, with a leading batch axis.

This is the only implementation of the loop's rules: the triggers (9)/(19), the loss cap N and
the newest-wins buffers (Assumption 2, with their disorder count), the bound rule (5), the law
(10) and the ESO (14), (16)-(17). ``etpc simulate``, the batched sweeps, the test-bed and the
public classes (:class:`~etpc.controller.ETPController`, :class:`~etpc.event_trigger.EventTrigger`,
:class:`~etpc.network.Link`) all call these functions, so a batch of one is the single run bit
for bit. Every instance b of a batch is advanced by the same code on its own rows, and nothing
reads across rows: a member's result does not depend on the other members.

:func:`sample` is the order of events of one sample (:mod:`etpc.simulate`), top to bottom.
State lives in named tuples of arrays (built by :mod:`etpc.kernel_state`), row b for instance b:

* ``Ctrl`` (constants of one controller) and ``CtrlState`` (ẑ, the held u, the input ring:
  [u_j, ū_j] of the last ``hist_len`` instants, flat, stored twice in a row);
* ``Sensor`` (σ_y, Ω_y) and ``SensorState`` (the held y);
* ``LinkState``: per-send-instant delays and loss draws (from the seed, a block at a time), the
  packets in flight (one slot per send instant of the last ``max delay + 1``), the receiver's
  buffer, and the tallies (sent, lost, disorder, bound violations);
* ``Log`` (per-sample arrays, or length 0 when nobody asked for them) and ``Acc`` (summary
  accumulators: memory flat in the duration).
"""

from __future__ import annotations

import numpy as np

from ._jit import inner, jit
from .kernel_types import (  # noqa: F401  (re-exported)
    DISORDER,
    LOST,
    SENT,
    VIOLATIONS,
    Acc,
    Ctrl,
    CtrlState,
    LinkState,
    Log,
    Sensor,
    SensorState,
)

__all__ = ["Ctrl", "CtrlState", "Sensor", "SensorState", "LinkState", "Log", "Acc",
           "SENT", "LOST", "DISORDER", "VIOLATIONS", "fires", "loss_capped", "newer",
           "violates", "link_send", "link_deliver", "control_law", "eso_update",
           "controller_sample", "record_applied", "sample", "accumulate", "run_linear",
           "external_sample", "account_log"]


@inner
def _copy(dst, src):
    for i in range(dst.shape[0]):
        dst[i] = src[i]


# --- triggers (9), (19) ------------------------------------------------------------------------

@jit
def fires(value, held, omega, sigma, first):
    """(9)/(19): send when (v − v_sent)ᵀ Ω (v − v_sent) > σ vᵀ Ω v; always at the first sample
    and when σ = 0 (time-triggered, Remark 1)."""
    if first or sigma == 0.0:
        return True
    lhs = 0.0
    rhs = 0.0
    n = value.shape[0]
    for i in range(n):
        ei = value[i] - held[i]
        for j in range(n):
            lhs += ei * omega[i, j] * (value[j] - held[j])
            rhs += value[i] * omega[i, j] * value[j]
    return lhs > sigma * rhs


# --- links: loss cap N, newest wins, bounds (5) ------------------------------------------------

@jit
def loss_capped(draw, run_of_losses, cap):
    """A drawn loss happens unless N = ``cap`` packets in a row were lost already."""
    return draw and run_of_losses < cap


@jit
def newer(timestamp, held):
    """Assumption 2: a packet replaces the buffer's only when its timestamp is newer (−1:
    empty buffer)."""
    return timestamp > held


@jit
def violates(k, T, h1, h2, last_send_by):
    """Rule (5) at k for a buffer holding the packet sent at T (−1: none yet).

    The sender held that value until its next send, so the measured delay is consistent with
    [h_1, h_2] unless it is below h_1, or a newer packet sent by k − h_2 (``last_send_by``, the
    latest send at or before k − h_2, −1 if none) has still not arrived.
    """
    if T >= 0 and k - T < h1:
        return True
    return last_send_by > T


@inner
def link_send(lk, b, k, payload):
    """Send ``payload`` with timestamp k on instance b's link; True when the packet is lost.
    The draws of k are at ``k mod`` their length: a run streamed block by block holds one."""
    drawn = k % lk.delays.shape[1]
    lost = loss_capped(lk.loss[b, drawn], lk.run_losses[b], lk.cap)
    lk.run_losses[b] = lk.run_losses[b] + 1 if lost else 0
    slot = k % lk.stamp.shape[1]
    lk.stamp[b, slot] = k
    if lost:
        lk.arrival[b, slot] = -1
    else:
        arrival = k + lk.delays[b, drawn]
        lk.arrival[b, slot] = arrival
        lk.due[b, arrival % lk.due.shape[1]] += 1  # packets due at that instant
    _copy(lk.payload[b, slot], payload)
    lk.latest_send[b] = k
    lk.counts[b, SENT] += 1
    if lost:
        lk.counts[b, LOST] += 1
    if lk.sent.shape[1]:
        lk.sent[b, k] = True
        lk.lost[b, k] = lost
    return lost


@inner
def link_deliver(lk, b, k):
    """Deliver the packets due at k, oldest first, into the newest-wins buffer; count the
    discarded ones (disorder) and the bound rule (5). Returns (T, violated)."""
    ring = lk.stamp.shape[1]
    h2 = lk.h2
    lk.last_send[b, k % (h2 + 1)] = lk.latest_send[b]
    keep = lk.discarded.shape[1] > 0
    due = lk.due[b, k % ring]
    lk.due[b, k % ring] = 0
    slot = (k + 1) % ring  # of the oldest send instant still in the ring, k − ring + 1
    found = 0
    for i in range(ring if due else 0):
        ts = k - ring + 1 + i
        this, slot = slot, slot + 1 if slot + 1 < ring else 0
        if found == due:  # nothing else arrives at k
            break
        if ts < 0 or lk.stamp[b, this] != ts or lk.arrival[b, this] != k:
            continue
        found += 1
        if newer(ts, lk.T[b]):
            lk.T[b] = ts
            _copy(lk.held[b], lk.payload[b, this, :])
        else:
            lk.counts[b, DISORDER] += 1
            if keep:
                lk.discarded[b, ts] = True
        if keep:
            lk.dar[b, ts] = k  # becomes k − T below, once every arrival at k is in
    if keep and due:
        for i in range(ring):
            ts = k - ring + 1 + i
            if ts >= 0 and lk.stamp[b, ts % ring] == ts and lk.arrival[b, ts % ring] == k:
                lk.dar[b, ts] = k - lk.T[b]
    by = lk.last_send[b, (k - h2) % (h2 + 1)] if k >= h2 else -1
    bad = violates(k, lk.T[b], lk.h1, h2, by)
    if bad:
        lk.counts[b, VIOLATIONS] += 1
    return lk.T[b], bad


# --- controller: law (10), trigger (8)-(9), ESO (14), (16)-(17) --------------------------------

@inner
def control_law(c, z, r, out):
    """(10): ũ_k = [K_z, K_w C_w] ẑ̄_k + N_r r_k (``out`` receives ũ_k)."""
    for i in range(out.shape[0]):
        acc = 0.0
        for j in range(z.shape[0]):
            acc += c.K_aug[i, j] * z[j]
        for j in range(r.shape[0]):
            acc += c.N_r[i, j] * r[j]
        out[i] = acc


@jit
def record_applied(c, cs, b, k, u_applied):
    """Ω_k's input (17): the ū_k the actuator applied, into the ring (``oracle`` mode)."""
    m = u_applied.shape[0]
    at = (k % c.hist_len) * 2 * m + m
    far = c.hist_len * 2 * m
    h = cs.hist[b]
    for j in range(m):
        h[at + j] = u_applied[j]
        h[at + far + j] = u_applied[j]


@inner
def _record_u(c, cs, b, k, u):
    m = u.shape[0]
    at = (k % c.hist_len) * 2 * m
    far = c.hist_len * 2 * m
    h = cs.hist[b]
    for j in range(m):
        h[at + j] = u[j]
        h[at + far + j] = u[j]


@inner
def _acknowledged_delay(c, cs, b, T, ack):
    """CA delay assumed after the newest acknowledged instant T − 1 (docs/theory.md, section
    7): the packet applied over [T − 1, T) was sent at ``ack`` (−1: none yet)."""
    if T != cs.ack_from[b]:
        cs.ack_from[b] = T
        cs.ack_delay[b] = c.h2_ca if ack < 0 else min(T - 1 - ack, c.h2_ca)
    return cs.ack_delay[b]


@inner
def _rows_dot(A, rows, col0, v, off, n, acc):
    """acc[q] + Σ_{c<n} A[rows[q], col0 + c] · v[off + col0 + c] for the four rows q, each
    summed in column order: four independent sums, which the CPU overlaps. (The rows and v
    are sliced first, so that the loop indexes them from 0 with no negative-index checks.)"""
    r0, r1, r2, r3 = A[rows[0], col0:], A[rows[1], col0:], A[rows[2], col0:], A[rows[3], col0:]
    t = v[off + col0:]
    a0, a1, a2, a3 = acc
    for col in range(n):
        a0 += r0[col] * t[col]
        a1 += r1[col] * t[col]
        a2 += r2[col] * t[col]
        a3 += r3[col] * t[col]
    return a0, a1, a2, a3


@inner
def eso_update(c, cs, b, k, T, y_tilde, ack):
    """ẑ_{k+1} by (14) with e_k of (16) and Ω_k(d) of (17), d = min(k − T, h_2^SC).

    Z_d, 𝒜^d ℒ and the window matrix M_d are rows of the gain schedule; M_d acts on the
    inputs [u_j, ū_j] of instants k − W..k (oldest first). Before the first sensor packet
    (T = −1) the ESO only predicts: ẑ_{k+1} = 𝒜 ẑ_k + ℬ̃ u_k.
    """
    z = cs.z[b]
    nz = z.shape[0]
    nxt = cs.z_next[b]
    if T < 0:
        u = cs.u_held[b]
        for i in range(nz):
            acc = 0.0
            for j in range(nz):
                acc += c.A_aug[i, j] * z[j]
            for j in range(u.shape[0]):
                acc += c.B_tilde_aug[i, j] * u[j]
            nxt[i] = acc
        _copy(z, nxt)
        return
    d = min(k - T, c.h2_sc)
    size = c.window + 1
    m = cs.u_held.shape[1]
    m2 = 2 * m
    start = (k + 1 - size) % c.hist_len
    shift = start
    if c.acknowledged:  # ū_j estimated as u_{j − delay}
        shift = (k + 1 - size - _acknowledged_delay(c, cs, b, T, ack)) % c.hist_len
    # The ring (flat, twice over so that a window never wraps) stores instant after instant
    # [u_j, ū_j], so M_d's column col (window row col // 2m, oldest first) multiplies entry
    # u0 + col; acknowledged inputs read each ū at a0 + col instead, the u of the instant
    # ``delay`` before.
    h = cs.hist[b]
    u0 = start * m2
    a0 = shift * m2 - m if c.acknowledged else u0
    cols = c.M.shape[2]
    for i in range(0, nz, 4):  # rows i..i+3 of ẑ_{k+1} at once (the last repeated if past nz)
        rows = (i, min(i + 1, nz - 1), min(i + 2, nz - 1), min(i + 3, nz - 1))
        acc = _rows_dot(c.Z[d], rows, 0, z, 0, nz, (0.0, 0.0, 0.0, 0.0))
        acc = _rows_dot(c.AdL[d], rows, 0, y_tilde, 0, y_tilde.shape[0], acc)
        if u0 == a0:  # the window is one contiguous run of the ring
            acc = _rows_dot(c.M[d], rows, 0, h, u0, cols, acc)
        else:
            for base in range(0, cols, m2):
                acc = _rows_dot(c.M[d], rows, base, h, u0, m, acc)
                acc = _rows_dot(c.M[d], rows, base + m, h, a0, m, acc)
        for q in range(4):
            nxt[rows[q]] = acc[q]
    _copy(z, nxt)


@jit
def controller_sample(c, cs, b, k, T, y_tilde, ack, r):
    """Law (10), trigger (8)-(9), ESO (14) for instance b at k; True when a CA packet must go.
    ũ_k is left in ``cs.u_tilde[b]`` and the kept u_k in ``cs.u_held[b]``."""
    u_tilde = cs.u_tilde[b]
    control_law(c, cs.z[b], r, u_tilde)
    fired = fires(u_tilde, cs.u_held[b], c.omega_u, c.sigma_u, cs.first[b])
    if fired:
        cs.first[b] = False
        _copy(cs.u_held[b], u_tilde)
    _record_u(c, cs, b, k, cs.u_held[b])
    eso_update(c, cs, b, k, T, y_tilde, ack)
    return fired


# --- one sample --------------------------------------------------------------------------------

@inner
def sample(c, cs, sen, ss, sc, ca, lg, b, k, y, r):
    """Events 2-5 of sample k for instance b, given the plant's y_k; ū_k is then
    ``ca.held[b]`` (zeros until the first CA packet arrives).

    2. sensor trigger (19); an SC packet (k, ỹ_k, ack) goes out if it fired;
    3. the SC link delivers into the controller's buffer (newest wins), rule (5);
    4. law (10), trigger (8)-(9), a CA packet if it fired, ESO (14) with ỹ_{k−d};
    5. the CA link delivers to the actuator; it applies the newest ū_k (0 before any packet).
    """
    p = y.shape[0]
    keep = lg.y.shape[1] > 0
    if keep:
        _copy(lg.z_hat[b, k], cs.z[b])
    # 2.
    sc_fired = fires(y, ss.y_held[b], sen.omega_y, sen.sigma_y, ss.first[b])
    if sc_fired:
        ss.first[b] = False
        _copy(ss.y_held[b], y)
        packet = ss.packet[b]
        for i in range(p):
            packet[i] = y[i]
        packet[p] = ca.T[b]  # ack: the control packet applied over [k − 1, k)
        link_send(sc, b, k, packet)
    # 3.
    T, sc_bad = link_deliver(sc, b, k)
    # 4.
    ca_fired = controller_sample(c, cs, b, k, T, sc.held[b, :p], int(sc.held[b, p]), r)
    if ca_fired:
        link_send(ca, b, k, cs.u_held[b])
    # 5.
    T_ca, ca_bad = link_deliver(ca, b, k)
    u_applied = ca.held[b]  # zeros until the first packet arrives
    if not c.acknowledged:
        record_applied(c, cs, b, k, u_applied)
    if keep:
        _copy(lg.y[b, k], y)
        _copy(lg.u_tilde[b, k], cs.u_tilde[b])
        _copy(lg.u[b, k], cs.u_held[b])
        _copy(lg.u_applied[b, k], u_applied)
        lg.d_sc[b, k] = k - T if T >= 0 else -1
        lg.d_ca[b, k] = k - T_ca if T_ca >= 0 else -1
        lg.sc_sent[b, k] = sc_fired
        lg.ca_sent[b, k] = ca_fired
        lg.violation_sc[b, k] = sc_bad
        lg.violation_ca[b, k] = ca_bad


@inner
def accumulate(acc, lg, b, k, y_s, r):
    """Summary accumulators of sample k: Σ|y_s − r|, the last window of it, its maximum."""
    err = 0.0
    for i in range(y_s.shape[0]):
        err += abs(y_s[i] - r[i])
    if lg.y_s.shape[1]:
        _copy(lg.y_s[b, k], y_s)
    acc.err_sum[b] += err
    acc.tail[b, k % acc.tail.shape[1]] = err
    if not np.isfinite(err):
        acc.finite[b] = False
    if np.isnan(err):
        acc.max_err[b] = err  # and stays NaN, as numpy's max would
    elif err > acc.max_err[b]:
        acc.max_err[b] = err
    acc.k_done[b] = k + 1


@jit
def external_sample(c, cs, sen, ss, sc, ca, lg, acc, b, k, y, y_s, r):
    """One sample for a plant advanced outside (observers watching): ū_k is then
    ``ca.held[b]``."""
    sample(c, cs, sen, ss, sc, ca, lg, b, k, y, r)
    accumulate(acc, lg, b, k, y_s, r)


@jit
def account_log(sc, ca, lg, acc, b, sc_sent, ca_sent, y_s, r):
    """Instance b's link tallies and summary accumulators for the samples of a log kept
    outside this loop (a real-time run): each sample's sends go through :func:`link_send`,
    then both links deliver (rule (5) into ``lg.violation_sc``/``violation_ca`` when kept)
    in the order of :func:`sample`, and y_s, r through :func:`accumulate`. The links' delays
    and losses must be those the run's packets met (its trace)."""
    keep = lg.violation_sc.shape[1] > 0
    for k in range(y_s.shape[0]):
        if sc_sent[k]:
            link_send(sc, b, k, sc.held[b])  # payloads do not enter the tallies
        sc_bad = link_deliver(sc, b, k)[1]
        if ca_sent[k]:
            link_send(ca, b, k, ca.held[b])
        ca_bad = link_deliver(ca, b, k)[1]
        if keep:
            lg.violation_sc[b, k] = sc_bad
            lg.violation_ca[b, k] = ca_bad
        accumulate(acc, lg, b, k, y_s[k], r[k])


@inner
def _product(M, v, out):
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(v.shape[0]):
            acc += M[i, j] * v[j]
        out[i] = acc
    return out


@jit
def run_linear(c, cs, sen, ss, sc, ca, lg, acc, A, B, F, C, Cs, x, w, ref, bound, k0, k1,
               scratch):
    """Samples k0..k1−1 of every instance on the linear plant (1): output, events 2-5, then
    x_{k+1} = A x_k + B ū_k + F w_k (event 6) and the divergence check (stop codes 1: not
    finite, 2: |x| > ``bound``). ``scratch``: 3 rows of at least max(p, p_s, n) numbers.
    ``w`` and ``ref`` hold sample k at row ``k mod`` their length, like the links' draws; ``w``
    has one row per instance, or one for all (a disturbance that does not depend on the seed)."""
    n = x.shape[1]
    span = ref.shape[0]
    y = scratch[0, :C.shape[0]]
    y_s = scratch[1, :Cs.shape[0]]
    nxt = scratch[2, :n]
    for b in range(x.shape[0]):
        if acc.stop[b]:
            continue
        xb = x[b]
        wb = w[min(b, w.shape[0] - 1)]
        for k in range(k0, k1):
            row = k % span
            _product(C, xb, y)
            _product(Cs, xb, y_s)
            if lg.x.shape[1]:
                _copy(lg.x[b, k], xb)
            sample(c, cs, sen, ss, sc, ca, lg, b, k, y, ref[row])
            u_applied = ca.held[b]
            accumulate(acc, lg, b, k, y_s, ref[row])
            for i in range(n):
                v = 0.0
                for j in range(n):
                    v += A[i, j] * xb[j]
                for j in range(u_applied.shape[0]):
                    v += B[i, j] * u_applied[j]
                for j in range(w.shape[2]):
                    v += F[i, j] * wb[row, j]
                nxt[i] = v
            _copy(xb, nxt)
            square = 0.0
            for i in range(n):
                square += xb[i] * xb[i]
            if not square <= bound * bound:  # also true for NaN
                acc.stop[b] = 2 if np.isfinite(square) else 1
                break
