"""The facet (zonotope) method of the anti-backlash test against an independent LP, including
degenerate poses and large redundancy (n = 16 drives)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rpmap.feasibility.facets import good_half_facets
from rpmap.signs import sign_matrix


def lp_good(J: np.ndarray, s: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Independent oracle: is {T : J⁺ᵀ D(s) T = 0, lo ≤ T ≤ hi} non-empty? (scaled by max hi)"""
    scale = hi.max()
    A = J.T * s
    A = A / np.maximum(np.linalg.norm(A, axis=1, keepdims=True), 1e-300)
    result = linprog(
        np.zeros(len(s)),
        A_eq=A,
        b_eq=np.zeros(A.shape[0]),
        bounds=list(zip(lo / scale, hi / scale, strict=True)),
        method="highs-ds",
        options={"primal_feasibility_tolerance": 1e-10},
    )
    assert result.status in (0, 2), result.message
    return result.status == 0


def check_against_lp(J, lo, hi, signs=None):
    n = J.shape[1]
    good = good_half_facets(J, lo, hi)
    matrix = sign_matrix(n)
    ks = range(2 ** (n - 1)) if signs is None else signs
    for p in range(J.shape[0]):
        for k in ks:
            assert good[p, k] == lp_good(J[p], matrix[k], lo, hi), (p, k)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(3, 6),
    data=st.data(),
    seed=st.integers(0, 2**32 - 1),
    entries=st.sampled_from(["normal", "integer"]),
    box=st.booleans(),
)
def test_facets_equal_an_independent_lp(n, data, seed, entries, box):
    m = data.draw(st.integers(1, n - 1))
    rng = np.random.default_rng(seed)
    if entries == "normal":
        J = rng.normal(size=(4, n, m))
    else:  # parallel and zero rows of N are common here: the degenerate cases
        J = rng.choice([-1.0, -0.5, 0.0, 0.5, 1.0], size=(4, n, m))
    J = J[np.linalg.matrix_rank(J) == m]
    lo = np.full(n, 1e-6) if not box else rng.uniform(0.5, 1.0, n)
    hi = lo * 1e6 if not box else lo * rng.uniform(1.2, 30.0, n)
    check_against_lp(J, lo, hi)


def test_symmetric_four_drive_point_robot_at_its_centre():
    angles = np.radians([45, 135, 225, 315])
    J = np.stack([np.cos(angles), np.sin(angles)], -1)[None]
    lo = np.full(4, 1e-6)
    good = good_half_facets(J, lo, lo * 1e6)
    strings = {k for k in range(8) if good[0, k]}
    # s0 = s2 and s1 = s3 with drive 0 '+': '+-+-' (5) and '++++' (0)
    assert strings == {0, 5}


@pytest.mark.parametrize("m", [6, 14])
def test_sixteen_drives(m, rng):
    """n = 16 (65 536 sign vectors): exact and fast; a sample of sign vectors against the LP."""
    J = rng.normal(size=(2, 16, m))
    lo = np.full(16, 1e-6)
    check_against_lp(J, lo, lo * 1e6, signs=rng.choice(2**15, size=40, replace=False))


@pytest.mark.parametrize(("n", "m"), [(16, 6), (12, 4), (9, 3)])
def test_number_of_good_sign_vectors_is_the_number_of_chambers(n, m, rng):
    """Generic J⁺: the good sign vectors are the chambers of n central hyperplanes in general
    position in R^r, r = n − m, whose number is 2·Σ_{i<r} C(n−1, i) (Zaslavsky) — an oracle that
    shares nothing with the facet method. The force ratio bound 1e6 does not bite on generic poses."""
    from math import comb

    from rpmap.feasibility import DriveBounds, make_engine

    r = n - m
    J = rng.normal(size=(3, n, m))
    lo = np.full(n, 1e-6)
    result = make_engine("nullspace").test(J, DriveBounds(lo, np.full(n, np.inf)))
    expected = 2 * sum(comb(n - 1, i) for i in range(r))
    assert result.good.sum(axis=1).tolist() == [expected] * 3
