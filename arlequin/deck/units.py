"""Numbers with units: ``"36 mm"`` -> 0.036, with a check of the physical dimension.

A deck value is either a plain number, taken as SI, or a string ``"<number> <unit>"`` converted
once when the deck is read. The conversion multiplies the decimal number by the decimal SI factor
of the unit exactly and rounds once, so ``"36 mm"`` gives the float nearest 0.036, the same float
as writing ``0.036``.

Units are parsed by pint (its own tokenizer, no Python ``eval``). The registry is created once at
import and never modified: it is an immutable constant. Parsing pint's definition files takes
about half a second, so pint keeps the parsed registry in ``<user cache>/pint`` (keyed on the
definitions' content, pint's and Python's versions); a cache file that cannot be read is
dropped and the registry parsed afresh (:func:`_new_registry`).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import sys
from decimal import Decimal, DecimalException, InvalidOperation
from types import MappingProxyType

from arlequin import user_cache_dir
from arlequin.deck.errors import UnitError


def _import_pint():
    """``import pint`` without dask: with dask installed pint imports ``dask.base`` (0.2-0.4 s)
    to accept dask arrays as magnitudes, which no deck has. pint decides by
    ``importlib.util.find_spec("dask")``, which is None while ``sys.modules["dask"]`` is None;
    the entry is removed right after, so a later ``import dask`` (``arlequin sweep
    --scheduler``) imports it as usual. Where dask or pint was imported before, nothing changes."""
    if "pint" in sys.modules or "dask" in sys.modules:
        import pint

        return pint
    sys.modules["dask"] = None  # type: ignore[assignment]
    try:
        import pint
    finally:
        if "dask" in sys.modules and sys.modules["dask"] is None:
            del sys.modules["dask"]
    return pint


pint = _import_pint()

#: where pint keeps its parsed registry: arlequin's per-user cache folder, never the package
UNITS_CACHE = "pint"


def _new_registry():
    """pint's default registry, parsed from its disk cache in ``<user cache>/pint`` when there.

    The cache is pint's own (flexcache: pickles named by a hash of the definitions' content and
    of pint's and Python's versions, so an upgrade never reads an old file). Any error with it
    (a truncated or foreign file, a folder that cannot be written) removes the folder and parses
    the definitions afresh without a cache: the cache can cost time, never correctness."""
    folder = os.path.join(user_cache_dir(), UNITS_CACHE)
    try:
        return pint.UnitRegistry(cache_folder=folder)
    except Exception:  # flexcache / pickle raise many types; the registry below is the judge
        shutil.rmtree(folder, ignore_errors=True)
        return pint.UnitRegistry()


__all__ = [
    "DIMENSIONS",
    "is_quantity_text",
    "split_quantity",
    "to_si",
    "to_si_any",
    "ureg",
]

#: The unit registry (pint's default definitions; "us" is the microsecond, "g" the gram).
ureg = _new_registry()

#: dimension name -> (SI unit, phrase for messages)
DIMENSIONS = MappingProxyType(
    {
        "dimensionless": ("dimensionless", "a number"),
        "length": ("m", "a length"),
        "time": ("s", "a time"),
        "mass": ("kg", "a mass"),
        "pressure": ("Pa", "a pressure"),
        "density": ("kg/m^3", "a density"),
        "velocity": ("m/s", "a velocity"),
        "acceleration": ("m/s^2", "an acceleration"),
        "force": ("N", "a force"),
        "energy": ("J", "an energy"),
        "strain_rate": ("1/s", "a strain rate"),
        "temperature": ("K", "a temperature"),
        "specific_heat": ("J/(kg*K)", "a specific heat"),
        "angular_velocity": ("rad/s", "an angular velocity"),
        "inertia": ("kg*m^2", "a moment of inertia"),
    }
)

_SI_UNIT = MappingProxyType(
    {name: ureg.parse_units(unit) for name, (unit, _) in DIMENSIONS.items()}
)

# A decimal number, then optionally a unit that starts with a letter (or µ, %, °, or / for a
# reciprocal unit: "1e3 /s").
_QUANTITY = re.compile(
    r"^\s*(?P<number>[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)"
    r"\s*(?P<unit>(?:[A-Za-z\u00b5\u03bc%\u00b0/][A-Za-z0-9\u00b5\u03bc%\u00b0_/*^.() \-]*)?)\s*$"
)


#: Longest text read as a quantity; longer text is not one (and the pattern's backtracking stays
#: cheap on huge strings).
MAX_QUANTITY_TEXT = 100


def split_quantity(text: str) -> tuple[Decimal, str] | None:
    """``"36 mm"`` -> (Decimal('36'), 'mm'); ``"0.5"`` -> (Decimal('0.5'), ''); else None."""
    if len(text) > MAX_QUANTITY_TEXT:
        return None
    match = _QUANTITY.match(text)
    if match is None:
        return None
    try:
        number = Decimal(match["number"])
    except InvalidOperation:  # pragma: no cover - the regex admits only valid decimals
        return None
    return number, match["unit"].strip()


def is_quantity_text(text: str) -> bool:
    """True when ``text`` reads as a number with an optional, known unit."""
    parts = split_quantity(text)
    if parts is None:
        return False
    return parts[1] == "" or _parse_unit(parts[1]) is not None


def _parse_unit(text: str):
    if text.startswith("/"):  # "1e3 /s": a reciprocal unit
        text = "1" + text
    try:
        unit = ureg.parse_units(text)
    except Exception:  # pint raises several unrelated types for bad unit text
        return None
    return unit if isinstance(unit, pint.Unit) else None


def _scaled(number: Decimal, factor: Decimal, value: object) -> float:
    """number x factor as a finite float (an exponent beyond Decimal's range is not finite)."""
    try:
        x = float(number * factor)
    except DecimalException:
        raise UnitError("must be finite (the number is beyond the float range)", value) from None
    return _check_finite(x, value)


def _decimal_factor(x: float) -> Decimal:
    """The decimal a float conversion factor stands for. A quotient of exact factors carries a
    float error (g/cm^3: 1e-3 / 1e-6 is 999.9999999999999): when the factor rounded to 15
    significant digits is a decimal of at most 12 (1000), it is that decimal; otherwise (km/h:
    0.2777777777777778) the float's shortest repr, as before."""
    short = Decimal(format(x, ".15g")).normalize()
    if len(short.as_tuple().digits) <= 12:
        return short
    return Decimal(repr(x))


def _factor(unit, target) -> Decimal:
    # pint gives the factor as a float; its decimal is the exact factor (1e-3 for mm)
    return _decimal_factor(float(ureg.Quantity(1.0, unit).to(target).magnitude))


def _check_finite(x: float, value: object) -> float:
    if not math.isfinite(x):
        raise UnitError("must be finite", value)
    return x


def _plain_number(value: int | float) -> float:
    """A YAML number as a finite float (an integer beyond the float range is not finite)."""
    try:
        x = float(value)
    except OverflowError:
        raise UnitError("must be finite (the number is beyond the float range)", value) from None
    return _check_finite(x, value)


def to_si(value: object, dimension: str) -> float:
    """Convert a deck value to a float in SI units of ``dimension``.

    Parameters
    ----------
    value : int, float or str
        A number (already SI) or a string ``"<number> <unit>"``; a unit-less numeric string is
        a number.
    dimension : str
        A key of :data:`DIMENSIONS`.

    Raises
    ------
    UnitError
        Not a number, an unknown unit, a unit of another dimension, or not finite.
    """
    si_name, phrase = DIMENSIONS[dimension]
    rule = f"must be {phrase}"
    if dimension != "dimensionless":
        rule += f" (a number in {si_name} or a string with a unit)"
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise UnitError(rule, value)
    if isinstance(value, (int, float)):
        return _plain_number(value)
    parts = split_quantity(value)
    if parts is None:
        raise UnitError(rule, value)
    number, unit_text = parts
    if unit_text == "":
        return _check_finite(float(number), value)
    unit = _parse_unit(unit_text)
    if unit is None:
        raise UnitError(f'unknown unit "{unit_text}" ({rule})', value)
    target = _SI_UNIT[dimension]
    if unit.dimensionality != target.dimensionality:
        raise UnitError(f"must be {phrase}", value)
    # degC, degF: an affine scale, converted as such (not by a factor)
    if dimension == "temperature" and float(ureg.Quantity(0.0, unit).to(target).magnitude) != 0.0:
        return _check_finite(float(ureg.Quantity(float(number), unit).to(target).magnitude), value)
    return _scaled(number, _factor(unit, target), value)


def to_si_any(value: object) -> tuple[float, str | None]:
    """Convert a number or quantity of any known dimension to SI.

    Returns the SI value and the name of its dimension in :data:`DIMENSIONS` (``None`` for a
    unit of another dimension, converted to SI base units).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise UnitError("must be a number or a string with a unit", value)
    if isinstance(value, (int, float)):
        return _plain_number(value), "dimensionless"
    parts = split_quantity(value)
    if parts is None:
        raise UnitError("must be a number or a string with a unit", value)
    number, unit_text = parts
    if unit_text == "":
        return _check_finite(float(number), value), "dimensionless"
    unit = _parse_unit(unit_text)
    if unit is None:
        raise UnitError(f'unknown unit "{unit_text}"', value)
    for name, target in _SI_UNIT.items():
        if unit.dimensionality == target.dimensionality:
            return _scaled(number, _factor(unit, target), value), name
    base = ureg.Quantity(1.0, unit).to_base_units()
    factor = _decimal_factor(float(base.magnitude))
    return _scaled(number, factor, value), None
