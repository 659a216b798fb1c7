"""The building blocks of deck models, shared by :mod:`arlequin.deck.schema` and the materials.

A material module (:mod:`arlequin.materials`) declares its own deck keys as a subclass of
:class:`MaterialSpec` built from these types; the schema assembles the materials of the registry
into one discriminated union. This module imports nothing of the schema nor of the materials, so
that both can import it.

Numeric types accept a number in SI or a string with a unit of the right dimension
(:mod:`arlequin.deck.units`) and hold the SI float after validation. Validators raise
``PydanticCustomError("deck", ...)`` whose context carries ``issues = ((sub_path, rule, value),
...)``, which :mod:`arlequin.deck.load` reports each at its own key path.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, ValidationError
from pydantic_core import PydanticCustomError

from arlequin.deck.errors import NO_VALUE, UnitError
from arlequin.deck.units import split_quantity, to_si

__all__ = [
    "Acceleration",
    "Force",
    "Length",
    "MAX_INDEX",
    "RANGES",
    "MaterialSpec",
    "NonNegative",
    "NonNegativeLength",
    "NonNegativeTime",
    "Number",
    "Positive",
    "PositiveDensity",
    "PositiveLength",
    "PositiveMass",
    "PositivePressure",
    "PositiveTime",
    "Problems",
    "Spec",
    "Velocity",
    "choice",
    "fail",
    "flag",
    "in_range",
    "integer",
    "quantity",
    "range_problem",
    "with_error",
]


# --------------------------------------------------------------------------------------------
# Error plumbing
# --------------------------------------------------------------------------------------------
def fail(rule: str, value: object = NO_VALUE, sub: tuple = ()) -> PydanticCustomError:
    """The error of one problem at ``sub`` (a key path below the value being validated)."""
    return PydanticCustomError(
        "deck", "{rule}", {"rule": rule, "issues": ((tuple(sub), rule, value),)}
    )


class Problems:
    """Collects the problems found by one model validator, raised together."""

    def __init__(self) -> None:
        self.items: list[tuple[tuple, str, object]] = []

    def add(self, sub: str | tuple, rule: str, value: object = NO_VALUE) -> None:
        self.items.append(((sub,) if isinstance(sub, (str, int)) else tuple(sub), rule, value))

    def raise_any(self) -> None:
        if self.items:
            rule = "; ".join(rule for _, rule, _ in self.items)
            raise PydanticCustomError("deck", "{rule}", {"rule": rule, "issues": tuple(self.items)})


def with_error(
    exc: ValidationError, error: PydanticCustomError, data, title: str
) -> ValidationError:
    """The model-level ``error`` (on input ``data``) and the errors of ``exc``, for a wrap
    validator whose rule across keys must be reported with the keys' own problems, not only once
    they are fixed."""
    details = [
        {
            "type": PydanticCustomError(e["type"], "{rule}", e["ctx"]),
            "loc": e["loc"],
            "input": e["input"],
        }
        if e["type"] == "deck"
        else {k: e[k] for k in ("type", "loc", "input", "ctx") if k in e}
        for e in exc.errors(include_url=False)
    ]
    return ValidationError.from_exception_data(
        title, [{"type": error, "loc": (), "input": data}, *details]
    )


# --------------------------------------------------------------------------------------------
# Value types
# --------------------------------------------------------------------------------------------
def _bounds_rule(gt, ge, lt, le) -> str:
    lo, lo_in = (ge, True) if ge is not None else (gt, False)
    hi, hi_in = (le, True) if le is not None else (lt, False)
    if lo is not None and hi is not None:
        return f"must be in {'[' if lo_in else '('}{_num(lo)}, {_num(hi)}{']' if hi_in else ')'}"
    if lo is not None:
        return f"must be {'>=' if lo_in else '>'} {_num(lo)}"
    return f"must be {'<=' if hi_in else '<'} {_num(hi)}"


#: The physical range of every deck number, by dimension: (largest magnitude, smallest positive
#: value of a key that must be > 0, the SI unit, why). A deck value outside it is refused when the
#: deck is read: it is far outside any physical model (or its products overflow float64), and
#: what it would size (steps, particles, cells) could not be built.
RANGES = MappingProxyType(
    {
        "dimensionless": (1e12, 1e-12, "", "a coefficient beyond 1e12 is not physical"),
        "length": (1e5, 1e-9, "m", "100 km at most, 1 nm at least"),
        "time": (1e6, 1e-15, "s", "11.6 days at most, 1 fs at least"),
        "mass": (1e15, 1e-12, "kg", "1e15 kg at most, 1 ng at least"),
        "pressure": (1e13, 1e-3, "Pa", "ten times the stiffness of diamond at most"),
        "density": (1e5, 1e-3, "kg/m^3", "four times the densest element at most"),
        "velocity": (3e8, 0.0, "m/s", "the speed of light at most"),
        "acceleration": (1e15, 0.0, "m/s^2", "1e15 m/s^2 at most"),
        "force": (1e15, 0.0, "N", "1e15 N at most"),
        "energy": (1e18, 0.0, "J", "1e18 J at most"),
        "strain_rate": (1e12, 1e-12, "1/s", "1e12 /s at most"),
        "temperature": (1e6, 1e-3, "K", "1e6 K at most"),
        "specific_heat": (1e6, 1e-3, "J/(kg*K)", "1e6 J/kg/K at most"),
        "angular_velocity": (1e9, 1e-12, "rad/s", "1e9 rad/s at most"),
        "inertia": (1e18, 1e-30, "kg m^2", "1e18 kg m^2 at most"),
    }
)


def _num(x: float) -> str:
    return f"{x:g}"


def range_problem(x: float, dimension: str, positive: bool = False) -> str | None:
    """The rule that SI value ``x`` of ``dimension`` breaks in :data:`RANGES`, or None.

    ``positive``: the key must be > 0, so that a value below the smallest positive one is refused
    too (a spacing of 1e-300 m, a time step of 5e-324 s).
    """
    hi, lo, unit, why = RANGES[dimension]
    unit = f" {unit}" if unit else ""
    if abs(x) > hi:
        bound = f"<= {_num(hi)}" if x > 0 or positive else f">= {_num(-hi)}"
        return f"must be {bound}{unit} ({why})"
    if positive and 0.0 < x < lo:
        return f"must be >= {_num(lo)}{unit} ({why})"
    return None


def in_range(x: float, dimension: str, value: object = NO_VALUE, sub: tuple = (),
             positive: bool = False) -> float:
    """``x`` if it lies in the physical range of ``dimension``, else the deck error."""
    rule = range_problem(x, dimension, positive)
    if rule is not None:
        raise fail(rule, x if value is NO_VALUE else value, sub)
    return x


def quantity(dimension: str, gt=None, ge=None, lt=None, le=None):
    """float in SI of ``dimension``, with optional bounds (checked after conversion), and always
    within the physical range of the dimension (:data:`RANGES`)."""

    def convert(value):
        try:
            return to_si(value, dimension)
        except UnitError as exc:
            raise fail(exc.rule, exc.value) from None

    metadata: list = [BeforeValidator(convert)]
    positive = gt is not None and gt >= 0.0
    rule = _bounds_rule(gt, ge, lt, le) if any(b is not None for b in (gt, ge, lt, le)) else ""

    def check(x: float) -> float:
        if (
            (gt is not None and not x > gt)
            or (ge is not None and not x >= ge)
            or (lt is not None and not x < lt)
            or (le is not None and not x <= le)
        ):
            raise fail(rule, x)
        return in_range(x, dimension, positive=positive)

    metadata.append(AfterValidator(check))
    return Annotated[(float, *metadata)]


#: Largest count of nodes, elements or particles: indices are int32 (connectivity, neighbours).
MAX_INDEX = 2**31 - 1


def integer(ge: int | None = None, le: int | None = None):
    """int, also from a float or a unit-less string of an integral value; optional bounds."""
    rule = "must be an integer" + (
        f" in [{ge}, {le}]" if ge is not None and le is not None
        else f" >= {ge}" if ge is not None
        else f" <= {le}" if le is not None
        else ""
    )

    def convert(value):
        n = None
        if isinstance(value, bool):
            n = None
        elif isinstance(value, int):
            n = value
        elif isinstance(value, float) and value.is_integer():
            n = int(value)
        elif isinstance(value, str) and split_quantity(value) is not None:
            try:
                x = to_si(value, "dimensionless")
            except UnitError:
                x = math.nan
            n = int(x) if math.isfinite(x) and x.is_integer() else None
        if n is None:
            raise fail(rule, value)
        if ge is not None and n < ge:
            raise fail(f"must be an integer >= {ge}", value)
        if le is not None and n > le:
            raise fail(f"must be an integer <= {le}", value)
        return n

    return Annotated[int, BeforeValidator(convert)]


def flag():
    """bool, from true or false only (not 0, 1 or "yes")."""
    rule = "must be true or false"

    def check(value):
        if not isinstance(value, bool):
            raise fail(rule, value)
        return value

    return Annotated[bool, BeforeValidator(check)]


def choice(*options: str):
    """One of the strings ``options`` (a Literal, with the deck's message)."""
    rule = "must be one of " + " | ".join(options)

    def check(value):
        if not isinstance(value, str) or value not in options:
            raise fail(rule, value)
        return value

    return Annotated[Literal[options], BeforeValidator(check)]


Number = quantity("dimensionless")
NonNegative = quantity("dimensionless", ge=0.0)
Positive = quantity("dimensionless", gt=0.0)
Length = quantity("length")
NonNegativeLength = quantity("length", ge=0.0)
PositiveLength = quantity("length", gt=0.0)
NonNegativeTime = quantity("time", ge=0.0)
PositiveTime = quantity("time", gt=0.0)
PositiveMass = quantity("mass", gt=0.0)
PositivePressure = quantity("pressure", gt=0.0)
PositiveDensity = quantity("density", gt=0.0)
Velocity = quantity("velocity")
Acceleration = quantity("acceleration")
Force = quantity("force")


# --------------------------------------------------------------------------------------------
# Models
# --------------------------------------------------------------------------------------------
class Spec(BaseModel):
    """Base of every deck model: frozen, unknown keys refused."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class MaterialSpec(Spec):
    """Base of the material specs: the keys every material has.

    Each material module of the registry (:data:`arlequin.materials.MATERIALS`) subclasses it as
    ``Spec`` with ``model: Literal["<its deck name>"]`` and its own keys; a deck material is
    validated against the discriminated union of those classes
    (:func:`arlequin.deck.schema.material_spec`), which picks the class by ``model``.

    Attributes
    ----------
    model : str
        The registry name (the deck's ``model:``).
    density : float
        Reference density rho0 (kg/m^3), > 0.
    """

    model: str
    density: PositiveDensity
