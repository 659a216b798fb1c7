"""Unit strings in decks: conversion to SI and refusal of the wrong dimension."""

import math

import pytest

from arlequin.deck.errors import UnitError
from arlequin.deck.units import is_quantity_text, to_si, to_si_any


@pytest.mark.parametrize(
    ("text", "dimension", "expected"),
    [
        ("36 mm", "length", 0.036),
        ("0.25 mm", "length", 0.00025),
        ("30 GPa", "pressure", 3e10),
        ("19.3 MPa", "pressure", 1.93e7),
        ("8 us", "time", 8e-6),
        ("25 us", "time", 2.5e-5),
        ("15 g", "mass", 0.015),
        ("664 m/s", "velocity", 664.0),
        ("-664 m/s", "velocity", -664.0),
        ("2300 kg/m^3", "density", 2300.0),
        ("9.81 m/s^2", "acceleration", 9.81),
        ("3 kN", "force", 3000.0),
        ("-3000 N", "force", -3000.0),
        ("2 J", "energy", 2.0),
        ("150.5mm", "length", 0.1505),
        # quotients of prefixed units: pint's float factor (999.9999999999999 for g/cm^3) is
        # taken as the decimal it stands for
        ("7.85 g/cm^3", "density", 7850.0),
        ("2.3 g/cm^3", "density", 2300.0),
        ("1 mm/us", "velocity", 1000.0),
        ("200 km/h", "velocity", 200.0 / 3.6),
        ("1 in", "length", 0.0254),
    ],
)
def test_unit_string_converts_to_the_same_float_as_the_si_literal(text, dimension, expected):
    # The decimal number times the decimal SI factor is exact, then rounded once: the result is
    # the float nearest the true value, i.e. the same float as the SI literal (no tolerance).
    assert to_si(text, dimension) == expected


def test_plain_numbers_and_numeric_strings_are_taken_as_si():
    assert to_si(2300, "density") == 2300.0
    assert to_si(-0.0005, "length") == -0.0005
    assert to_si("30e-6", "time") == 30e-6
    assert to_si("1.0e4", "dimensionless") == 1.0e4


@pytest.mark.parametrize(
    ("value", "dimension", "rule"),
    [
        ("30 GPa", "length", "must be a length"),
        ("5 mm", "time", "must be a time"),
        ("8 us", "pressure", "must be a pressure"),
        ("664 m/s", "force", "must be a force"),
        ("15 g", "length", "must be a length"),
        ("1 mm", "dimensionless", "must be a number"),
    ],
)
def test_unit_of_the_wrong_dimension_is_refused(value, dimension, rule):
    with pytest.raises(UnitError) as info:
        to_si(value, dimension)
    assert info.value.rule == rule
    assert info.value.value == value


@pytest.mark.parametrize("value", ["abc", "12 parsecz", True, None, [1, 2], {"a": 1}, "", "1 2"])
def test_values_that_are_no_quantity_are_refused(value):
    with pytest.raises(UnitError):
        to_si(value, "length")


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, "1e999 m"])
def test_non_finite_values_are_refused(value):
    with pytest.raises(UnitError, match="finite"):
        to_si(value, "length")


def test_any_dimension_conversion_names_the_dimension_found():
    assert to_si_any("3 kN") == (3000.0, "force")
    assert to_si_any("3 m/s") == (3.0, "velocity")
    assert to_si_any(1.5) == (1.5, "dimensionless")


def test_quantity_text_is_told_apart_from_expressions():
    assert is_quantity_text("36 mm")
    assert is_quantity_text("0.5")
    assert not is_quantity_text("x*1000")
    assert not is_quantity_text("2*x")
    assert not is_quantity_text("exp(-x)")
    assert not is_quantity_text("2 x")  # "x" is no unit
