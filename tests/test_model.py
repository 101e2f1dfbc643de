"""Plant and gain validation (issue: etpc core, item 1)."""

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
    (dict(Ts=0), "Ts: expected a positive"),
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
