"""Linear, static and eigen solvers behind one small interface.

- :func:`factorize` gives a :class:`Factorization` of a sparse symmetric matrix (MKL PARDISO when
  it is installed, scipy SuperLU otherwise) whose ``solve`` takes one or many right-hand sides.
- :func:`solve_static` solves K u = f with fixed DOFs and multipoint constraints.
- :func:`free_modes` and :func:`constrained_modes` return a :class:`Modes` record.
"""

from .constraints import Constraints
from .eigen import Modes, constrained_modes, free_modes
from .linear import Factorization, available_solvers, default_solver, factorize
from .static import solve_static

__all__ = [
    "Constraints", "Factorization", "Modes", "available_solvers", "constrained_modes",
    "default_solver", "factorize", "free_modes", "solve_static",
]
