"""Plant and gain validation, and Plant.from_statespace over python-control and scipy."""

import numpy as np
import pytest

from etpc.model import Gains, ModelError, Plant

EX2 = dict(A=[[1, 0.01], [0, 1]], B=[0, 0.001], F=[0, 0.001], C=[[1, 0]], Cs=[[1, 0]], Ts=0.01)


def test_accepts_lists_arrays_and_scalars():
    p = Plant(**EX2)
    assert (p.n, p.m, p.q, p.p, p.ps, p.r) == (2, 1, 1, 1, 1, 1)
    s = Plant(A=0.9, B=1, F=1, C=1, Cs=1, Ts=1)
    assert s.A.shape == (1, 1)
    q = Plant(**{k: (np.asarray(v) if k != "Ts" else v) for k, v in EX2.items()})
    assert np.array_equal(q.A, p.A)


def test_augmented_matrices_follow_eq4():
    p = Plant(**EX2)
    assert np.allclose(p.A_aug, [[1, 0.01, 0], [0, 1, 0.001], [0, 0, 1]])
    assert np.allclose(p.C_aug, [[1, 0, 0]])


@pytest.mark.parametrize("change, field", [
    (dict(A=[[1, 0], [0, 0]]), "A: must be invertible"),
    (dict(B=[1, 2, 3]), "B: expected shape 2x*"),
    (dict(C=[[1, 0, 0]]), "C: expected shape *x2"),
    (dict(A=[[1, np.nan], [0, 1]]), "A: entries must be finite"),
    (dict(Ts=0), "Ts: expected a finite number > 0"),
    (dict(Ts=True), "Ts: expected a finite number > 0"),
    (dict(Aw=[[1.5]]), "Aw: spectral radius"),
    (dict(A=[[1, 2, 3]]), "A: expected a square"),
])
def test_bad_plant_names_the_field(change, field):
    with pytest.raises(ModelError, match=field.replace("*", r"\*")):
        Plant(**{**EX2, **change})


def test_assumption5_names_the_matrix_and_radius():
    p = Plant(**EX2)
    with pytest.raises(ModelError, match=r"A \+ BK is not Schur \(spectral radius 1\b"):
        Gains([[0, 0]], [0.57, 3.62, 60]).checked(p)
    with pytest.raises(ModelError, match=r"𝒜 − ℒ𝒞 is not Schur"):
        Gains([[-50, -45]], [0, 0, 0]).checked(p)
    with pytest.raises(ModelError, match="L: expected shape 3x1"):
        Gains([[-50, -45]], [0.57, 3.62]).checked(p)


def test_dt_and_ts_are_one_field():
    p = Plant(**{**EX2, "Ts": None}, dt=0.02)
    assert p.dt == p.Ts == 0.02
    with pytest.raises(ModelError, match="dt: given twice"):
        Plant(**EX2, dt=0.02)
    with pytest.raises(ModelError, match="dt: required"):
        Plant(**{**EX2, "Ts": None})


def test_f_and_cs_default_to_b_and_c():
    p = Plant(A=EX2["A"], B=EX2["B"], C=EX2["C"], dt=0.01)
    assert np.array_equal(p.F, p.B) and np.array_equal(p.Cs, p.C)


def test_repr_is_one_readable_line():
    text = repr(Plant(**EX2))
    assert "\n" not in text and text.startswith("Plant(A=[[1, 0.01], [0, 1]], B=[[0], [0.001]]")
    assert "dt=0.01" in text


def test_from_statespace_python_control_and_scipy_agree():
    control = pytest.importorskip("control")
    from scipy import signal
    A, B, C = [[1, 0.01], [0, 1]], [[0], [0.001]], [[1, 0]]
    a = Plant.from_statespace(control.ss(A, B, C, 0, 0.01))
    b = Plant.from_statespace(signal.dlti(A, B, C, 0, dt=0.01))
    for key in ("A", "B", "F", "C", "Cs", "Aw", "Cw"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert a.dt == b.dt == 0.01
    assert np.array_equal(a.A, A) and np.array_equal(a.B, B) and np.array_equal(a.F, B)
    # the optional F and Cs reach the plant
    c = Plant.from_statespace(control.ss(A, B, C, 0, 0.01), F=[[1], [0]], Cs=[[0, 1]])
    assert np.array_equal(c.F, [[1], [0]]) and np.array_equal(c.Cs, [[0, 1]])


@pytest.mark.parametrize("dt, match", [(0, "sys.dt: 0 is a continuous-time system"),
                                       (None, "sys.dt: None is a continuous-time system")])
def test_from_statespace_refuses_continuous_time(dt, match):
    from types import SimpleNamespace
    sys = SimpleNamespace(A=EX2["A"], B=[[0], [0.001]], C=EX2["C"], D=0, dt=dt)
    with pytest.raises(ModelError, match=match):
        Plant.from_statespace(sys)


def test_from_statespace_continuous_python_control_and_scipy():
    control = pytest.importorskip("control")
    from scipy import signal
    with pytest.raises(ModelError, match="continuous-time"):
        Plant.from_statespace(control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0))
    with pytest.raises(ModelError, match="continuous-time"):
        Plant.from_statespace(signal.lti([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0))


def test_from_statespace_unspecified_period_needs_dt():
    control = pytest.importorskip("control")
    sys = control.ss(EX2["A"], [[0], [0.001]], EX2["C"], 0, True)
    with pytest.raises(ModelError, match="pass the sampling period as dt"):
        Plant.from_statespace(sys)
    assert Plant.from_statespace(sys, dt=0.05).dt == 0.05
    with pytest.raises(ModelError, match="dt: 0.05 differs from sys.dt = 0.01"):
        Plant.from_statespace(control.ss(EX2["A"], [[0], [0.001]], EX2["C"], 0, 0.01), dt=0.05)


def test_from_statespace_refuses_feedthrough_and_non_systems():
    control = pytest.importorskip("control")
    with pytest.raises(ModelError, match="sys.D: must be zero"):
        Plant.from_statespace(control.ss(EX2["A"], [[0], [0.001]], EX2["C"], 1, 0.01))
    with pytest.raises(ModelError, match="sys: expected a state-space system"):
        Plant.from_statespace(control.tf([1], [1, -0.5], 0.01))
