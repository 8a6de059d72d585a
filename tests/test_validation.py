"""The argument checks every layer of sb3_noisy_a3c shares (sb3_noisy_a3c/common/validation.py)."""

import numpy as np
import pytest

from sb3_noisy_a3c.common.validation import check_choice, check_int, check_positive, check_probability


@pytest.mark.parametrize("value", [1, 5, np.int64(4), np.int32(1)])
def test_int_accepts_integers_of_python_and_numpy(value):
    check_int("n", value)


@pytest.mark.parametrize("value", [0, -3, 2.0, True, "3", None])
def test_int_refuses_the_rest(value):
    with pytest.raises(ValueError, match=r"n must be an integer >= 1, got "):
        check_int("n", value)


def test_int_minimum_and_none():
    check_int("n", 0, minimum=0)
    check_int("n", None, allow_none=True)
    with pytest.raises(ValueError, match="an integer >= 2 or None"):
        check_int("n", 1, minimum=2, allow_none=True)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -1.0, 0.0, True, "1"])
def test_positive_refuses(value):
    with pytest.raises(ValueError, match="lr must be a finite number > 0"):
        check_positive("lr", value)


def test_positive_accepts_numpy_and_zero_when_asked():
    check_positive("lr", np.float32(1e-3))
    check_positive("sigma", 0.0, allow_zero=True)


@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan"), False])
def test_probability_refuses(value):
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\]"):
        check_probability("gamma", value)


def test_choice_lists_what_is_accepted():
    check_choice("update", "async", ("averaged", "async"))
    with pytest.raises(ValueError, match="Unknown update 'sync'; accepted values: averaged, async"):
        check_choice("update", "sync", ("averaged", "async"))
