"""robot_envs.validation, the argument checks of the configs and controllers, and the configs that use them."""

from __future__ import annotations

import numpy as np
import pytest

from robot_envs.control import ForceConfig, HandoverController, ServoConfig
from robot_envs.hand import HandScript
from robot_envs.validation import (
    as_vec3,
    check_finite,
    check_int,
    check_non_negative,
    check_positive,
    check_time,
    is_finite_number,
)


@pytest.mark.parametrize("value", [0, 1, -2.5, 3.0, np.float32(0.5), np.float64(2.0), np.int64(3)])
def test_numbers_are_finite_numbers(value: object) -> None:
    assert is_finite_number(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), float("nan"), float("inf"), -float("inf"), "1", None, [1.0]])
def test_bools_and_non_finite_values_are_not(value: object) -> None:
    assert not is_finite_number(value)


def test_checks_name_the_argument_and_what_is_accepted() -> None:
    with pytest.raises(ValueError, match=r"^speed must be a finite speed in m/s > 0, got 0$"):
        check_positive("speed", 0, "speed in m/s")
    with pytest.raises(ValueError, match=r"^pause must be a finite number >= 0, got -1\.0$"):
        check_non_negative("pause", -1.0)
    with pytest.raises(ValueError, match=r"^reward must be a finite number, got nan$"):
        check_finite("reward", float("nan"))
    with pytest.raises(ValueError, match=r"^ticks must be an integer >= 1, got True$"):
        check_int("ticks", True, minimum=1)
    with pytest.raises(ValueError, match=r"^ticks must be an integer >= 1, got 2\.0$"):
        check_int("ticks", 2.0, minimum=1)
    with pytest.raises(ValueError, match=r"^ticks must be an integer >= 0, got -1$"):
        check_int("ticks", -1, minimum=0)
    check_positive("speed", np.float32(0.1))
    check_non_negative("pause", 0)
    check_int("ticks", np.int64(4), minimum=1)


def test_vectors_and_tick_times() -> None:
    np.testing.assert_array_equal(as_vec3([1, 2, 3], "p"), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"p must be a 3-vector \(x, y, z\) in metres, got shape \(2,\)"):
        as_vec3([1.0, 2.0], "p")
    with pytest.raises(ValueError, match="p must be finite"):
        as_vec3([1.0, np.nan, 0.0], "p")
    check_time(0.0, None)
    check_time(1.0, 1.0)
    with pytest.raises(ValueError, match="must not decrease"):
        check_time(0.5, 1.0)
    with pytest.raises(ValueError, match="t must be a finite time in seconds, got True"):
        check_time(True, None)


def test_configs_refuse_flags_for_numbers() -> None:
    # a bool is an int to Python: each of these was accepted as 1 (or 0) where a number belongs
    with pytest.raises(ValueError, match="baseline_ticks"):
        ForceConfig(baseline_ticks=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dt"):
        ServoConfig(dt=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="approach_axis"):
        ServoConfig(approach_axis=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="speed"):
        HandScript([0.0, 0.0, 0.0]).append_move([1.0, 0.0, 0.0], float("inf"))
    with pytest.raises(ValueError, match="duration"):
        HandScript([0.0, 0.0, 0.0]).append_pause(-1.0)
    with pytest.raises(ValueError, match="target must be finite"):
        HandoverController([0.0, np.inf, 0.0])
