"""The one exception type a user sees.

Every check on user input (a mesh file, a material, a spec field) raises :class:`InputError`,
whose message is a single line naming the file and the field at fault. The CLI prints that line
and exits with status 2; anything else escaping is a bug.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator


class InputError(ValueError):
    """Bad user input, reported as one line: ``SOURCE: FIELD: problem``.

    Parameters
    ----------
    problem
        What is wrong, in words a user understands.
    source
        The file (or other origin, such as ``--material``) the bad value came from.
    field
        The field, group, element or option inside ``source`` that is at fault.
    """

    def __init__(self, problem: str, source: str | None = None, field: str | None = None) -> None:
        self.problem = problem
        self.source = source
        self.field = field
        parts = [p for p in (source, field) if p]
        super().__init__(": ".join(parts + [problem]))


class SolverError(RuntimeError):
    """A numerical step failed (no convergence, singular system, wrong number of rigid modes)."""


class FormatError(InputError):
    """A flexible-body file that is not what its format says: ``FILE: DATASET: problem``."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM, raised where Python next runs so that every ``finally`` and every
    temporary output is cleaned up (see :func:`wheelflex.cli.main`)."""

    def __init__(self, signum: int) -> None:
        import signal

        self.signum = signum
        super().__init__(signal.Signals(signum).name)


#: signals received while a command runs (:func:`wheelflex.cli.main` installs the handler). A
#: handler's exception is lost where it fires inside a C callback (gmsh's mesh-size callback runs
#: through ctypes, which prints and drops it), so the signal is also kept here: gmsh calls run in
#: :func:`signals_deferred`, and every output is checked again before it is renamed into place.
PENDING_SIGNALS: list[int] = []


#: depth of :func:`signals_deferred` blocks: the handler then only records the signal
_DEFERRED = [0]


def signal_received(signum: int) -> None:
    """The SIGINT/SIGTERM handler's work: record the signal, raise unless deferred."""
    PENDING_SIGNALS.append(signum)
    if not _DEFERRED[0]:
        raise Interrupted(signum)


@contextmanager
def signals_deferred() -> Iterator[None]:
    """A stop signal arriving inside the block is recorded, and raised as :class:`Interrupted`
    when the block ends: for C libraries that call back into Python through ctypes (gmsh's mesh
    size callback), where an exception would be printed and dropped."""
    _DEFERRED[0] += 1
    try:
        yield
    finally:
        _DEFERRED[0] -= 1
    raise_if_interrupted()


def raise_if_interrupted() -> None:
    """Raise :class:`Interrupted` if a stop signal arrived and has not been acted on."""
    if PENDING_SIGNALS:
        raise Interrupted(PENDING_SIGNALS[-1])
