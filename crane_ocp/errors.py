"""Errors raised by crane_ocp and the few validation helpers that raise them.

Every check of user input in the package goes through the helpers below, so that a
bad number is rejected before any solver runs, with a message that names the
parameter and the rule it broke.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

__all__ = ["CraneOCPError", "InvalidParameterError", "ValidityError", "InfeasibleProblemError",
           "SolverFailedError", "require_finite", "require_positive", "require_nonnegative",
           "require_in_range", "require_integer", "require_choice"]


_Check = TypeVar("_Check", bound=Callable[..., Any])


class CraneOCPError(Exception):
    """Base class of every error raised on purpose by crane_ocp."""


class _RuleError(CraneOCPError, ValueError):
    """A parameter broke a rule. Attributes ``parameter``, ``rule`` and ``value``."""

    def __init__(self, parameter: str, rule: str, value: Any = None) -> None:
        self.parameter = parameter
        self.rule = rule
        self.value = value
        shown = "" if value is None else f" = {value!r}"
        super().__init__(f"{parameter}{shown}: {rule}")


#: The ``Parameters`` section of the rule errors' docstrings (one constructor, one text).
_RULE_PARAMETERS = """

    Parameters
    ----------
    parameter : str
        Name of the parameter (or group of parameters) concerned.
    rule : str
        The rule it broke, in words.
    value : object, optional
        The value that was given (left out of the message when ``None``).
    """


class InvalidParameterError(_RuleError):
    __doc__ = ("A parameter is not a number of the required kind (NaN, infinite, wrong sign...)."
               '\n\n    The message reads ``"<parameter> = <value>: <rule>"``; attributes '
               "``parameter``, ``rule`` and ``value`` as given." + _RULE_PARAMETERS)


class ValidityError(_RuleError):
    __doc__ = ("Parameters are valid numbers but outside a closed form's domain of validity."
               + _RULE_PARAMETERS)


class InfeasibleProblemError(_RuleError):
    __doc__ = "A problem is infeasible by inspection (detected before any solve)." + (
        _RULE_PARAMETERS)


class SolverFailedError(CraneOCPError, RuntimeError):
    """Raised only where a caller explicitly asks for an optimal result (``require_success``).

    Parameters
    ----------
    status : str
        The solver's return status (e.g. IPOPT's ``"Infeasible_Problem_Detected"``).
    message : str
        Explanation appended to the message (empty for none).
    """

    def __init__(self, status: str, message: str = "") -> None:
        self.status = status
        detail = f": {message}" if message else ""
        super().__init__(f"solver failed with status {status!r}{detail}")

#: The parameters every ``require_*`` helper documents first.
_NAME_AND_VALUE = """

    Parameters
    ----------
    name : str
        Name of the checked value, used in the error message.
    value : object
        The value to check.
"""


def _name_and_value(check: _Check) -> _Check:
    """``check`` with :data:`_NAME_AND_VALUE` heading the parameters its docstring lists."""
    summary, _, more = (check.__doc__ or "").partition("\n\n")
    check.__doc__ = summary + _NAME_AND_VALUE + more
    return check


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise InvalidParameterError(name, "must be a real number, not a boolean", value)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(name, "must be a real number", value) from None
    return number


@_name_and_value
def require_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    number = _as_float(name, value)
    if not math.isfinite(number):
        raise InvalidParameterError(name, "must be finite (not NaN or infinite)", value)
    return number


@_name_and_value
def require_positive(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    number = require_finite(name, value)
    if number <= 0.0:
        raise InvalidParameterError(name, "must be > 0", value)
    return number


@_name_and_value
def require_nonnegative(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise unless it is finite and >= 0."""
    number = require_finite(name, value)
    if number < 0.0:
        raise InvalidParameterError(name, "must be >= 0", value)
    return number


@_name_and_value
def require_in_range(name: str, value: Any, lower: float, upper: float, *,
                     inclusive: bool = True) -> float:
    """Return ``value`` as a float, or raise unless ``lower <= value <= upper``.

    lower, upper : float
        Bounds of the admissible range (the value's unit).
    inclusive : bool
        Whether the bounds themselves are admissible.
    """
    number = require_finite(name, value)
    ok = lower <= number <= upper if inclusive else lower < number < upper
    if not ok:
        brackets = "[{}, {}]" if inclusive else "({}, {})"
        raise InvalidParameterError(name, "must lie in " + brackets.format(lower, upper), value)
    return number


@_name_and_value
def require_integer(name: str, value: Any, minimum: int = 1) -> int:
    """Return ``value`` as an int, or raise unless it is an integer >= ``minimum``.

    minimum : int
        Smallest admissible value.
    """
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        isinstance(value, float) and value.is_integer()):
        raise InvalidParameterError(name, "must be an integer", value)
    number = int(value)
    if number < minimum:
        raise InvalidParameterError(name, f"must be an integer >= {minimum}", value)
    return number


@_name_and_value
def require_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """Return ``value`` unless it is not one of ``choices``.

    choices : iterable of str
        The admissible values.
    """
    options = tuple(choices)
    if value not in options:
        raise InvalidParameterError(name, "must be one of " + ", ".join(map(repr, options)), value)
    return str(value)
