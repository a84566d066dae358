"""Names and units of the FMU variables.

- An FMU's model identifier becomes the file names ``NAME.fmu`` and
  ``binaries/<platform>/NAME.so`` and C symbols, so it follows the one rule of
  such names, :data:`susopt.output.names.IDENTIFIER` (ASCII letters, digits and
  underscores, not starting with a digit, at most 64 characters); anything
  else is refused with one line.
- :func:`check_variable_name`: every variable name follows the FMI 2.0
  ``structured`` naming convention in its ASCII subset (:data:`VARIABLE`:
  dotted identifiers with optional ``[i,j]`` indices, e.g.
  ``damper.rebound_scale``, ``K[1,3]``, ``preview.road_height[2]``).
- :func:`input_name`: the FMU name of a model disturbance: the road height
  under a wheel ``road_height`` (quarter car), ``road_height_front`` /
  ``_rear`` (half car), ``road_height_fl`` / ``_fr`` / ``_rl`` / ``_rr``
  (full car) and its rate ``road_rate...``; an sdof forcing keeps its name.
- :func:`output_unit`: the SI unit of a model output or state by its name.
- :func:`unit_definition`: the FMI ``BaseUnit`` exponents of a unit string.
"""

from __future__ import annotations

import re

_PART = r"[A-Za-z_][A-Za-z0-9_]*(?:\[[0-9]+(?:,[0-9]+)*\])?"
VARIABLE = re.compile(rf"{_PART}(?:\.{_PART})*")
"""A variable name (FMI 2.0 structured naming, ASCII)."""

CORNERS = {"front_left": "fl", "front_right": "fr", "rear_left": "rl", "rear_right": "rr"}
"""Full-car corner suffixes of the road inputs."""


def check_variable_name(name: str) -> str | None:
    """A problem with ``name`` as an FMI variable name, or None when it is valid."""
    if VARIABLE.fullmatch(name):
        return None
    return (f"{name!r} is not an FMI variable name: use ASCII letters, digits and underscores, "
            "dot-separated, not starting with a digit")


def input_name(disturbance: str) -> str:
    """FMU input name of the model disturbance ``disturbance`` (module doc)."""
    for prefix, base in (("road_velocity", "road_rate"), ("road", "road_height")):
        if disturbance == prefix or disturbance.startswith(prefix + "_"):
            corner = disturbance[len(prefix) + 1:]
            return f"{base}_{CORNERS.get(corner, corner)}" if corner else base
    return disturbance


_ANGLES = ("pitch", "roll")


def output_unit(name: str) -> str:
    """SI unit of a model output or state (``""``: dimensionless). Raises
    ValueError for a name no rule covers, so a new output cannot pass
    without a unit."""
    words = name.split("_")
    head = words[0]
    if head in _ANGLES:
        if name == head:
            return "rad"
        if name == f"{head}_rate":
            return "rad/s"
        if name == f"{head}_acceleration":
            return "rad/s^2"
    for key, unit in (("ratio", ""), ("excess", ""), ("force", "N"), ("acceleration", "m/s^2"), ("velocity", "m/s"),
                      ("displacement", "m"), ("travel", "m"), ("deflection", "m")):
        if key in words:
            return unit
    raise ValueError(f"no unit is known for the output {name!r}")


def plain_unit(unit: str) -> str:
    """The unit attribute of a unit string: ``""`` for the dimensionless ones (–, -)."""
    return "" if unit in ("", "-", "–", "1") else unit


_BASE = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "rad": {"rad": 1},
         "N": {"kg": 1, "m": 1, "s": -2}, "1": {}}


def unit_definition(unit: str) -> dict[str, int] | None:
    """Exponents of the SI base units of ``unit`` (``"N s/(m A)"`` ->
    kg 1, s -1, A -1), or None when it is not a product of powers of kg, m,
    s, A, rad and N with whole exponents (it is then declared by name only)."""
    numerator, _, denominator = unit.partition("/")
    if "(" in numerator or "/" in denominator.strip("()"):
        return None
    out: dict[str, int] = {}
    for part, sign in ((numerator, 1), (denominator.strip().removeprefix("(").removesuffix(")"), -1)):
        for token in part.split():
            symbol, _, power = token.partition("^")
            if symbol not in _BASE or not re.fullmatch(r"-?[0-9]*", power):
                return None
            for base, exponent in _BASE[symbol].items():
                out[base] = out.get(base, 0) + sign * exponent * int(power or 1)
    return {k: v for k, v in out.items() if v}
