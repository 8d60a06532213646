"""Fixed DOFs and linear multipoint constraints in master-slave form.

A constraint set maps independent DOFs v to all DOFs as u = T v + g: fixed DOFs take prescribed
values, each slave DOF is a linear combination of master DOFs plus an offset,
u_s = sum_k c_k u_mk + d_s (the form RBE2/RBE3 couplings take), and every other DOF is independent.
Solving then works on T^T K T, which stays symmetric positive definite for a well-posed problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from wheelflex.errors import InputError

_INT = np.zeros(0, dtype=np.int64)
_FLOAT = np.zeros(0)


def dofs_of(nodes: np.ndarray, components: str = "xyz") -> np.ndarray:
    """DOF indices (node-interleaved) of the given components of ``nodes``, shape (len(nodes) * k,)."""
    comp = np.array(["xyz".index(c) for c in components], dtype=np.int64)
    return (3 * np.asarray(nodes, dtype=np.int64)[:, None] + comp[None, :]).ravel()


@dataclass(frozen=True, eq=False)
class Constraints:
    """Fixed DOFs and multipoint constraints on ``n_dofs`` DOFs.

    Attributes
    ----------
    n_dofs : int
    fixed : ndarray (f,)
        Fixed DOF indices; ``fixed_values`` (f,) their prescribed values (m).
    slaves : ndarray (s,)
        Slave DOFs; ``offsets`` (s,) their constant parts.
    term_slave, term_master, term_coefficient : ndarray (t,)
        One row per term c * u_master of a slave's combination (index into ``slaves``).
    """

    n_dofs: int
    fixed: np.ndarray = field(default_factory=lambda: _INT)
    fixed_values: np.ndarray = field(default_factory=lambda: _FLOAT)
    slaves: np.ndarray = field(default_factory=lambda: _INT)
    offsets: np.ndarray = field(default_factory=lambda: _FLOAT)
    term_slave: np.ndarray = field(default_factory=lambda: _INT)
    term_master: np.ndarray = field(default_factory=lambda: _INT)
    term_coefficient: np.ndarray = field(default_factory=lambda: _FLOAT)

    def fix(self, dofs: np.ndarray, values: float | np.ndarray = 0.0) -> "Constraints":
        """A copy with ``dofs`` fixed at ``values`` (m)."""
        dofs = np.asarray(dofs, dtype=np.int64).ravel()
        values = np.broadcast_to(np.asarray(values, dtype=float), dofs.shape)
        return replace(
            self,
            fixed=np.concatenate([self.fixed, dofs]),
            fixed_values=np.concatenate([self.fixed_values, values]),
        )

    def tie(
        self,
        slaves: np.ndarray,
        masters: np.ndarray,
        coefficients: np.ndarray,
        offsets: np.ndarray | float = 0.0,
    ) -> "Constraints":
        """A copy with u[slaves[i]] = sum_k coefficients[i, k] u[masters[i, k]] + offsets[i].

        ``masters`` and ``coefficients`` have shape (s, k); a master may not itself be a slave.
        """
        slaves = np.asarray(slaves, dtype=np.int64).ravel()
        masters = np.asarray(masters, dtype=np.int64).reshape(len(slaves), -1)
        coefficients = np.asarray(coefficients, dtype=float).reshape(masters.shape)
        offsets = np.broadcast_to(np.asarray(offsets, dtype=float), slaves.shape)
        base = len(self.slaves)
        return replace(
            self,
            slaves=np.concatenate([self.slaves, slaves]),
            offsets=np.concatenate([self.offsets, offsets]),
            term_slave=np.concatenate([self.term_slave, base + np.repeat(np.arange(len(slaves)), masters.shape[1])]),
            term_master=np.concatenate([self.term_master, masters.ravel()]),
            term_coefficient=np.concatenate([self.term_coefficient, coefficients.ravel()]),
        )

    def _check(self) -> None:
        for name, dofs in (("fixed", self.fixed), ("slaves", self.slaves), ("masters", self.term_master)):
            if dofs.size and (dofs.min() < 0 or dofs.max() >= self.n_dofs):
                raise InputError(f"DOF index out of range 0..{self.n_dofs - 1}", "constraints", name)
        if np.unique(self.fixed).size != self.fixed.size:
            raise InputError("a DOF is fixed twice", "constraints", "fixed")
        if np.unique(self.slaves).size != self.slaves.size:
            raise InputError("a DOF is the slave of two constraints", "constraints", "slaves")
        if np.intersect1d(self.slaves, self.fixed).size:
            raise InputError("a DOF is both fixed and a slave", "constraints", "slaves")
        if np.intersect1d(self.slaves, self.term_master).size:
            raise InputError("a master DOF is itself a slave (chained constraints)", "constraints", "masters")

    def independent(self) -> np.ndarray:
        """The DOFs that remain unknowns, sorted."""
        mask = np.ones(self.n_dofs, dtype=bool)
        mask[self.fixed] = False
        mask[self.slaves] = False
        return np.flatnonzero(mask)

    def transformation(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """T (n_dofs, n_independent) and g (n_dofs,) with u = T v + g."""
        self._check()
        n = self.n_dofs
        free = self.independent()
        column = np.full(n, -1, dtype=np.int64)
        column[free] = np.arange(free.size)
        g = np.zeros(n)
        g[self.fixed] = self.fixed_values
        g[self.slaves] = self.offsets
        # terms on fixed masters become constants, terms on free masters become entries of T
        slave_dof = self.slaves[self.term_slave]
        on_free = column[self.term_master] >= 0
        np.add.at(g, slave_dof[~on_free], self.term_coefficient[~on_free] * g[self.term_master[~on_free]])
        rows = np.concatenate([free, slave_dof[on_free]])
        cols = np.concatenate([np.arange(free.size), column[self.term_master[on_free]]])
        vals = np.concatenate([np.ones(free.size), self.term_coefficient[on_free]])
        T = sp.csr_matrix((vals, (rows, cols)), shape=(n, free.size))
        return T, g

    @property
    def only_fixed(self) -> bool:
        return self.slaves.size == 0
