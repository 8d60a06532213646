"""Modal reduction: plain functions over K and M that return an orthogonalised
:class:`~reduction.basis.ReducedBasis` (Craig-Bampton so far; interfaces, modal + residual
flexibility, the frequency check and stress modes follow in the reduction issue)."""

from .basis import ReducedBasis, orthogonalise
from .craig_bampton import constraint_modes, craig_bampton

__all__ = ["ReducedBasis", "constraint_modes", "craig_bampton", "orthogonalise"]
