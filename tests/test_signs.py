"""Sign-vector helpers: index rule, round trips, s / -s mapping, parsing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.errors import PoseError
from rpmap.signs import (
    canonical_index,
    expand_canonical,
    mirror_index,
    parse_sign,
    sign_index,
    sign_matrix,
    sign_string,
)


def test_contract_example():
    assert parse_sign("+-+-", 4) == 5
    assert sign_string(5, 4) == "+-+-"
    assert sign_matrix(4)[5].tolist() == [1, -1, 1, -1]


def test_sign_matrix_rule_by_brute_force():
    n = 5
    S = sign_matrix(n)
    assert S.shape == (32, 5) and S.dtype == np.int8
    for k in range(2**n):
        expected = [-1 if (k >> (n - 1 - i)) & 1 else 1 for i in range(n)]
        assert S[k].tolist() == expected
    assert len({tuple(row) for row in S}) == 2**n


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_mirror_and_canonical_half(n):
    S = sign_matrix(n)
    k = np.arange(2**n)
    assert np.array_equal(S[mirror_index(k, n)], -S)
    # k < S/2 exactly when drive 0 is '+'
    assert np.array_equal(k < 2 ** (n - 1), S[:, 0] == 1)
    assert np.array_equal(S[canonical_index(k, n)][:, 0], np.ones(2**n))
    half = np.arange(2 ** (n - 1))
    full = expand_canonical(half)
    assert np.array_equal(full, canonical_index(k, n))


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 12).flatmap(lambda n: st.tuples(st.just(n), st.integers(0, 2**n - 1))))
def test_round_trips(n_k):
    n, k = n_k
    text = sign_string(k, n)
    assert len(text) == n and set(text) <= {"+", "-"}
    assert parse_sign(text, n) == k
    row = sign_matrix(n)[k]
    assert int(sign_index(row)) == k
    spaced = "[" + " ".join(f"{v:+d}" for v in row) + "]"
    assert parse_sign(spaced, n) == k
    assert parse_sign(",".join(str(v) for v in row), n) == k


def test_sign_index_vectorised():
    S = sign_matrix(4)
    assert np.array_equal(sign_index(S), np.arange(16))
    assert np.array_equal(sign_index(S.reshape(4, 4, 4)), np.arange(16).reshape(4, 4))


@pytest.mark.parametrize(
    "text", ["+-+", "+-+-+", "+-x-", "", "[1 -1 2 1]", "1,-1,,1", "abcd", "[+1 -1 +1]"]
)
def test_parse_rejects(text):
    with pytest.raises(PoseError):
        parse_sign(text, 4)


def test_parse_variants():
    assert parse_sign(" [ +1, -1, +1, -1 ] ", 4) == 5
    assert parse_sign("(1 -1 1 -1)", 4) == 5
    assert parse_sign("++++", 4) == 0
    assert parse_sign("----", 4) == 15


def test_bad_arguments():
    with pytest.raises(PoseError):
        sign_string(16, 4)
    with pytest.raises(PoseError):
        sign_matrix(0)
