"""FlightLevels: validation, parsing, the clearance rule."""

from __future__ import annotations

import math

import pytest

from skyroute._errors import InvalidInputError
from skyroute.map.level import DEFAULT_LEVELS_M, MAX_LEVEL_M, FlightLevels, parse_levels


def test_default_stack_is_sorted_and_under_the_ceiling() -> None:
    levels = FlightLevels()
    assert levels.altitudes_m == DEFAULT_LEVELS_M
    assert list(levels) == sorted(levels)
    assert levels.highest_m <= 120.0


def test_parse_and_text_round_trip() -> None:
    levels = parse_levels(" 30, 60 ,90")
    assert levels.altitudes_m == (30.0, 60.0, 90.0)
    assert parse_levels(levels.text()) == levels
    assert FlightLevels.single(45).altitudes_m == (45.0,)


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ((), "at least one"),
        ((60.0, 30.0), "strictly increasing"),
        ((30.0, 30.0), "must not repeat"),
        ((-10.0, 30.0), "> 0"),
        ((0.0,), "> 0"),
        ((30.0, math.nan), "finite"),
        ((30.0, math.inf), "finite"),
        ((30.0, MAX_LEVEL_M + 1), "at most 500"),
        (("30",), "finite numbers"),
        ((True,), "finite numbers"),
    ],
)
def test_bad_stacks_are_refused_in_one_line(values, needle) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError) as info:
        FlightLevels(values)
    text = str(info.value)
    assert needle in text
    assert "\n" not in text


@pytest.mark.parametrize("text", ["", " , ", "30,abc", "30;60"])
def test_bad_level_text_is_refused(text: str) -> None:
    with pytest.raises(InvalidInputError, match="--levels"):
        parse_levels(text)


def test_a_string_is_not_a_stack() -> None:
    with pytest.raises(InvalidInputError, match="list of altitudes"):
        FlightLevels("30,60")  # type: ignore[arg-type]


def test_lowest_level_must_clear_the_ground_by_the_clearance() -> None:
    assert FlightLevels((30.0, 60.0)).check_clearance(5.0).lowest_m == 30.0
    with pytest.raises(InvalidInputError, match="not above the clearance 30 m"):
        FlightLevels((30.0, 60.0)).check_clearance(30.0)
