"""Signal layout, validation, immutability, and the signal norm of Definition 3 (max form)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf import Interval, LipschitzBound, Signal, SignalError, SpecificationError, signal_norm
from stl_cbf.signal import as_weighting


def test_layout_and_attributes() -> None:
    sig = Signal(np.arange(6.0).reshape(3, 2), dt=0.5, exogenous={"B": [True, False, True]})
    assert len(sig) == 3 and sig.n == 2 and sig.dt == 0.5
    assert sig.duration == 1.0  # (T - 1) dt
    np.testing.assert_array_equal(sig.times, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(sig.exogenous["B"], [True, False, True])
    assert Signal([1.0, 2.0], dt=1.0).values.shape == (2, 1)  # (T,) read as (T, 1)


def test_immutable_and_copied() -> None:
    raw = np.zeros((3, 2))
    sig = Signal(raw, dt=1.0)
    raw[0, 0] = 5.0
    assert sig.values[0, 0] == 0.0  # a copy
    with pytest.raises(ValueError):
        sig.values[0, 0] = 1.0  # read-only
    with pytest.raises(AttributeError, match="immutable"):
        sig.dt = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"values": np.zeros((0, 2)), "dt": 1.0}, "non-empty"),
        ({"values": np.zeros((2, 2, 2)), "dt": 1.0}, r"\(T, n\)"),
        ({"values": [[0.0], [math.nan]], "dt": 1.0}, "sample 1 is not finite"),
        ({"values": np.zeros((2, 1)), "dt": 0.0}, "dt = 0.0"),
        ({"values": np.zeros((2, 1)), "dt": "fast"}, "dt = 'fast'"),
        ({"values": np.zeros((2, 1)), "dt": 1.0, "exogenous": {"B": [1, 2, 3]}}, "'B'"),
    ],
)
def test_rejects_bad_signals(kwargs: dict, match: str) -> None:
    with pytest.raises(SignalError, match=match):
        Signal(**kwargs)


def test_signal_norm_hand_values() -> None:
    # rows (3, 4, 7), (0, 0, 9), (6, 8, 0): Euclidean norms sqrt(74), 9, 10;
    # Q = diag(1, 1, 0) norms 5, 0, 10.
    v = np.array([[3.0, 4.0, 7.0], [0.0, 0.0, 9.0], [6.0, 8.0, 0.0]])
    Q = np.diag([1.0, 1.0, 0.0])
    assert signal_norm(v, 1.0, (0, 1), Q) == 5.0  # max(5, 0): the paper's typo (min) would say 0
    assert signal_norm(v, 1.0, (0, 1)) == 9.0  # max(sqrt(74) = 8.6, 9)
    assert signal_norm(v, 1.0, (0, math.inf), [1.0, 1.0, 0.0]) == 10.0  # diagonal given as (n,)
    assert signal_norm(v, 0.5, (0.5, 0.5), Q) == 0.0  # 0.5 s / 0.5 s -> sample 1 only
    assert signal_norm(v, 1.0, (5, 9)) == 0.0  # window past the end: no sample
    assert signal_norm(v, 1.0, Interval(2, 2, unit="samples")) == 10.0
    assert signal_norm(v, 1.0, LipschitzBound(1.0, (1.0, 2.0)), Q) == 10.0
    assert signal_norm(Signal(v, 1.0), 1.0, (0, 0)) == math.sqrt(74.0)


def test_weighting_validation() -> None:
    assert as_weighting(None) is None
    np.testing.assert_array_equal(as_weighting([1.0, 2.0]), np.diag([1.0, 2.0]))
    with pytest.raises(SpecificationError, match="not symmetric"):
        as_weighting([[1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(SpecificationError, match="positive semidefinite"):
        as_weighting([1.0, -1.0])
    with pytest.raises(SpecificationError, match="n = 3"):
        as_weighting(np.eye(2), n=3)
