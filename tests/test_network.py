"""The links of Sections 2.1-2.2: Figures 2 and 3, and properties of delays, losses, buffers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from etpc.network import (
    BernoulliLoss,
    ConstantDelay,
    GilbertElliottLoss,
    Link,
    NoLoss,
    ReceiverBuffer,
    Reseeded,
    TraceDelay,
    TraceLoss,
    UniformDelay,
)


def _run(link, steps, send=lambda k: True):
    """Send every sample (or when ``send(k)``); return measured delays and the buffer."""
    buf = ReceiverBuffer()
    delays, payloads = [], []
    for k in range(steps):
        if k < len(link.delays) and send(k):
            link.send(k, k)
        arrivals = link.deliver(k)
        assert all(p.arrival == k for p in arrivals), "packet used at a step it did not arrive"
        buf.receive(arrivals, k)
        delays.append(buf.delay(k))
        payloads.append(buf.payload)
    return delays, payloads, buf


def test_figure2_two_losses():
    link = Link(ConstantDelay(1), TraceLoss((False, True, True, False)), 2, horizon=4)
    delays, _, _ = _run(link, 5)
    assert delays[1:] == [1, 2, 3, 1]


def test_figure3_losses_and_disorder():
    # p[1] and p[4] lost; p[2] (delay 3) arrives after p[3] (delay 1) and is discarded.
    link = Link(TraceDelay((1, 1, 3, 1, 1, 2, 2)),
                TraceLoss((False, True, False, False, True, False, False)), 2, horizon=7)
    delays, _, buf = _run(link, 8)
    assert delays[1:] == [1, 2, 3, 1, 2, 3, 2]
    assert buf.disorder == 1
    assert [p.timestamp for p in link.packets if p.discarded] == [2]


def test_cap_on_consecutive_losses():
    link = Link(ConstantDelay(0), BernoulliLoss(1.0), 3, horizon=40)
    _run(link, 40)
    lost = [p.lost for p in link.packets]
    assert max(len(run) for run in "".join("L" if x else "." for x in lost).split(".")) == 3
    assert link.bounds == (0, 3)


def test_gilbert_elliott_bursts_are_deterministic():
    a = Link(UniformDelay(1, 3), GilbertElliottLoss(0.1, 0.3), 5, horizon=500, seed=7)
    b = Link(UniformDelay(1, 3), GilbertElliottLoss(0.1, 0.3), 5, horizon=500, seed=7)
    assert np.array_equal(a.delays, b.delays) and np.array_equal(a.loss_draws, b.loss_draws)
    assert 0 < a.loss_draws.mean() < 1


def test_uniform_hold_varies_slowly():
    link = Link(UniformDelay(1, 17, hold=50), NoLoss(), 0, horizon=1000, seed=1)
    assert np.all(link.delays.reshape(20, 50) == link.delays.reshape(20, 50)[:, :1])
    assert link.bounds == (1, 17)


def test_bad_models_name_the_field():
    with pytest.raises(ValueError, match="delay: need low <= high"):
        UniformDelay(3, 1)
    with pytest.raises(ValueError, match=r"loss.p: expected a finite number in \[0, 1\]"):
        BernoulliLoss(1.5)
    with pytest.raises(ValueError, match="delay.values"):
        TraceDelay(())
    with pytest.raises(ValueError, match=r"delay.high: expected a whole number in \[0, 2147"):
        UniformDelay(0, 2**31)


links = st.builds(
    lambda lo, span, p, cap, seed: Link(UniformDelay(lo, lo + span), BernoulliLoss(p), cap,
                                        horizon=120, seed=seed),
    st.integers(0, 4), st.integers(0, 6), st.floats(0, 0.9), st.integers(1, 4),
    st.integers(0, 2**32 - 1))


@settings(max_examples=60, deadline=None)
@given(links, st.integers(1, 5))
def test_link_properties(link, every):
    """Used only after arrival; newest wins; delay within (5) bounds; counts add up."""
    steps = 140
    delays, payloads, buf = _run(link, steps, send=lambda k: k % every == 0)
    sent = {p.timestamp: p for p in link.packets}
    newest = None
    for k in range(steps):
        arrived = [p.timestamp for p in link.packets if p.arrival is not None and p.arrival <= k]
        newest = max(arrived) if arrived else None
        assert payloads[k] == newest  # payload is the timestamp: newest arrived wins
        if newest is not None:
            assert sent[newest].arrival <= k
    h1, h2 = link.bounds
    if every == 1:  # time-triggered: measured delay is inside the declared bounds (5)
        first = min(p.arrival for p in link.packets if not p.lost)
        for k in range(first, 120):
            assert h1 <= delays[k] <= h2
            assert not link.bound_violated(k, buf.timestamp if k == steps - 1 else k - delays[k])
    delivered = [p for p in link.packets if not p.lost and p.arrival < steps]
    assert link.transmissions == len(link.packets) == len(delivered) + link.lost + sum(
        1 for p in link.packets if not p.lost and p.arrival >= steps)
    assert buf.received == len(delivered)
    assert buf.disorder == sum(p.discarded for p in link.packets)


def test_bound_violation_rule_uses_held_values():
    # Sent only at 0 and 10; delay 2; declared [1, 3]: a stale buffer is fine until the
    # packet of 10 is overdue.
    link = Link(ConstantDelay(2), NoLoss(), 0, horizon=30, bounds=(1, 3))
    buf = ReceiverBuffer()
    flags = []
    for k in range(20):
        if k in (0, 10):
            link.send(k, k)
        buf.receive(link.deliver(k), k)
        flags.append(link.bound_violated(k, buf.timestamp))
    assert not any(flags)
    late = Link(ConstantDelay(5), NoLoss(), 0, horizon=30, bounds=(1, 3))
    late.send(0, 0)
    assert late.bound_violated(3, None) and not late.bound_violated(2, None)
    fast = Link(ConstantDelay(0), NoLoss(), 0, horizon=30, bounds=(1, 3))
    fast.send(0, 0)
    assert fast.bound_violated(0, 0)


def test_link_without_horizon_draws_as_it_goes():
    link = Link(UniformDelay(1, 3), BernoulliLoss(0.2), 2, seed=3)
    for k in range(5000):       # far past the first block of draws: no IndexError
        link.send(k, k)
    assert link.transmissions == 5000 and len(link.delays) >= 5000
    sized = Link(UniformDelay(1, 3), BernoulliLoss(0.2), 2, horizon=5000, seed=3)
    assert sized.draws(5000)[0].shape == (5000,)


def test_reseeded_batch_draws_what_each_link_draws():
    # 3000 send instants are three blocks of 1024 (no horizon given); neither a hold of 7
    # nor traces of 10 and 3 entries divide a block, so each block must start where it is
    for link in (Link(UniformDelay(0, 9, hold=7), GilbertElliottLoss(0.1, 0.3), 2, seed=0),
                 Link(TraceDelay(tuple(range(10))), TraceLoss((True, False, False)), 1)):
        seeds = (np.random.SeedSequence(5), 11, 12)
        delays, loss = Reseeded(link, seeds).draws(3000)
        assert delays.shape == loss.shape == (3, 3000)
        for b, seed in enumerate(seeds):
            own = link.reseeded(seed).draws(3000)
            assert np.array_equal(delays[b], own[0]) and np.array_equal(loss[b], own[1])


def test_declared_bounds_follow_rule_5():
    from etpc.network import declared_bounds
    assert declared_bounds({"kind": "uniform", "low": 2, "high": 9}, 3) == (2, 12)
    assert declared_bounds(ConstantDelay(4), 0) == (4, 4)
    assert declared_bounds(ConstantDelay(4), 0, [1, 7]) == (1, 7)
    link = Link(UniformDelay(2, 9), BernoulliLoss(0.1), 3, horizon=10)
    assert link.bounds == declared_bounds(UniformDelay(2, 9), 3)
    with pytest.raises(ValueError, match="bounds"):
        declared_bounds(ConstantDelay(4), 0, [5, 2])
