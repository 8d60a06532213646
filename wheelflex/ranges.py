"""One parser for the value grids of the command line: ``A:B:N`` (N values from A to B) or a
comma-separated list, with the bounds each option needs (Campbell speeds, FRF frequencies,
sweep speeds and flat lengths)."""

from __future__ import annotations

import numpy as np

from .errors import InputError


def parse_grid(text: str, option: str, what: str, unit: str, *, lowest: float = 0.0, lowest_allowed: bool = True,
               lists: bool = True, at_least: int = 1, ascending: bool = False) -> np.ndarray:
    """The values of ``text`` for ``option``, as an array.

    Parameters
    ----------
    text
        ``A:B:N`` (N >= ``at_least`` values from A to B, A < B unless N = 1), or, with ``lists``,
        numbers separated by commas.
    option, what, unit
        For the messages: the option (``--speeds``), what its values are (``speeds``) and their unit.
    lowest, lowest_allowed
        Every value must be above ``lowest``, or equal to it when ``lowest_allowed``.
    ascending
        A list must be in ascending order (a grid always is).

    Raises
    ------
    InputError
        Naming the option: not a grid, a value out of bounds, a repeated value or, with
        ``ascending``, a list out of order.
    """
    sign = "<=" if lowest_allowed else "<"
    bounds = f"{lowest:g} {sign} A < B, N >= {at_least}"
    listed = f" or a list of {'ascending ' if ascending else ''}{what} in {unit}" if lists else f" in {unit}"
    syntax = InputError(f"expected A:B:N ({bounds}){listed}, got {text!r}", option)
    try:
        if ":" in text:
            a, b, n = text.split(":")
            a, b, n = float(a), float(b), int(n)
            if n < at_least or (n > 1 and not b > a) or not (a >= lowest if lowest_allowed else a > lowest):
                raise ValueError
            values = np.linspace(a, b, n)
        elif lists:
            values = np.array([float(v) for v in text.split(",") if v.strip()])
        else:
            raise ValueError
    except ValueError:
        raise syntax from None
    if values.size < at_least:
        raise syntax
    low = values >= lowest if lowest_allowed else values > lowest
    if not np.all(np.isfinite(values)) or not np.all(low):
        kind = "non-negative" if lowest == 0 and lowest_allowed else "positive" if lowest == 0 else f"{sign} {lowest:g}"
        raise InputError(f"expected {kind} numbers ({unit}), got {text!r}", option)
    if np.unique(values).size != values.size:
        raise InputError(f"repeated values in {text!r}", option)
    if ascending and np.any(np.diff(values) <= 0):
        raise InputError(f"{what} must be ascending, got {text!r}", option)
    return values
