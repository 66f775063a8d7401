"""Param (teleop_live/core/params.py): a value is accepted exactly when it lies within the declared
bounds; GUI ranges stay within them; the messages name the field and the interval."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from teleop_live.core.errors import ConfigError
from teleop_live.core.params import check_params, param, params

FINITE = st.floats(-1e6, 1e6, allow_nan=False)


@given(FINITE, FINITE, st.booleans(), st.booleans(), FINITE)
def test_accepted_exactly_inside_the_bounds(a, b, lo_open, hi_open, x):
    lo, hi = min(a, b), max(a, b)
    assume(lo < hi)
    kwargs = {"gt" if lo_open else "ge": lo, "lt" if hi_open else "le": hi}
    spec = param(0.0, **kwargs).metadata["teleop_live.param"]
    inside = (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)
    assert (spec.violation(x) is None) == inside
    if not inside:
        assert spec.violation(x) == f"must be {spec.interval()}, got {x}"


@given(st.floats(0, 10), st.floats(11, 100), st.booleans())
def test_gui_range_lies_within_the_bounds(lo, hi, lo_open):
    spec = param(1.0, **{"gt" if lo_open else "ge": lo}, le=hi).metadata["teleop_live.param"]
    low, high, step = spec.gui_range()
    assert low is not None and high is not None and step > 0
    assert spec.violation(low) is None and spec.violation(high) is None


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_is_refused(bad):
    spec = param(0.0).metadata["teleop_live.param"]
    assert spec.violation(bad) == f"must be finite, got {bad}"


def test_check_params_names_the_field_and_checks_lists_and_choices():
    @dataclasses.dataclass(frozen=True)
    class Example:
        k: float = param(1.0, gt=0.0, unit="1/s")
        v: tuple[float, ...] = param((0.5,), ge=0.0, le=1.0)
        mode: str = param("a", choices=("a", "b"))

        def __post_init__(self) -> None:
            check_params(self)

    assert params(Example)["k"].unit == "1/s"
    with pytest.raises(ConfigError, match=r"^k must be > 0, got 0.0$"):
        Example(k=0.0)
    with pytest.raises(ConfigError, match=r"^v\[1\] must be in \[0.0, 1.0\], got 2.0$"):
        Example(v=(0.5, 2.0))
    with pytest.raises(ConfigError, match=r"^mode must be one of a, b, got 'c'$"):
        Example(mode="c")
    with pytest.raises(TypeError, match="at most one lower bound"):
        param(1.0, gt=0.0, ge=0.0)
