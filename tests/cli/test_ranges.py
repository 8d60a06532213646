"""The one A:B:N / list parser of the command line."""

import numpy as np
import pytest

from wheelflex.errors import InputError
from wheelflex.ranges import parse_grid


def test_grids_and_lists():
    assert np.allclose(parse_grid("0:100:5", "--speeds", "speeds", "rad/s"), [0, 25, 50, 75, 100])
    assert np.allclose(parse_grid("10:10:1", "--speeds", "speeds", "rad/s"), [10.0])
    assert np.allclose(parse_grid("3,1", "--x", "values", "m"), [3.0, 1.0])


@pytest.mark.parametrize("text, options, message", [
    ("0:100", {}, "--o: expected A:B:N (0 <= A < B, N >= 1) or a list of values in m, got '0:100'"),
    ("5:1:3", {}, "--o: expected A:B:N"),
    ("0:10:4", {"lowest_allowed": False}, "--o: expected A:B:N (0 < A < B, N >= 1)"),
    ("1,2", {"lists": False, "at_least": 2}, "--o: expected A:B:N (0 <= A < B, N >= 2) in m, got '1,2'"),
    ("1:2:1", {"at_least": 2}, "--o: expected A:B:N"),
    ("0,1", {"lowest_allowed": False}, "--o: expected positive numbers (m)"),
    ("-1,1", {}, "--o: expected non-negative numbers (m)"),
    ("1,nan", {}, "--o: expected non-negative numbers"),
    ("2,2", {}, "--o: repeated values in '2,2'"),
    ("2,1", {"ascending": True}, "--o: values must be ascending"),
    ("", {}, "--o: expected A:B:N"),
])
def test_bad_grids_are_named(text, options, message):
    with pytest.raises(InputError) as err:
        parse_grid(text, "--o", "values", "m", **options)
    assert message in str(err.value)
