"""The generalized-α step's Newton iteration: the iteration matrix is formed and factored once a
step and kept while the chord iterations contract fast, re-formed when they do not, and the
stopping test (the error left, estimated from the observed contraction rate) keeps its promise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mbs.body import load_body
from mbs.integrator import REFRESH_RATE, GeneralizedAlpha, initial_acceleration, step
from mbs.scenario import read_scenario
from mbs.simulate import build_model, steady_rolling
from wheelflex.errors import SolverError
from spinning_bodies import wheelset_file

SCENARIO = """
[run]
duration = 0.01
step = 1e-5
[vehicle]
speed_kmh = 100
axle_load_kn = 140
[track]
model = "co-running"
[[defect]]
wheel = "tread_ring_right"
type = "flat"
length = 0.05
centre_deg = 181
"""


class Counting:
    """The model, counting its evaluations with and without derivatives; with ``spoil`` = α the
    velocity derivative of the first evaluation that forms them has α M/(h γ) added, so that the
    iteration matrix is (1 + α) M + h γ C + h² β' K: chord iterations on it contract by about
    α/(1 + α) (when M dominates, as at a 10 µs step); ``always`` spoils every such evaluation."""

    def __init__(self, model, h: float, spoil: float = 0.0, always: bool = False) -> None:
        self.model, self.n = model, model.n
        _, _, _, gamma = GeneralizedAlpha(rho_inf=0.9).coefficients
        self.shift = spoil / (h * gamma)
        self.always = always
        self.with_derivatives = self.without = 0

    def evaluate(self, t, state, derivatives=True):
        M, F, C, K = self.model.evaluate(t, state, derivatives)
        if derivatives:
            self.with_derivatives += 1
            if self.with_derivatives == 1 or self.always:
                C = C + self.shift * M
        else:
            self.without += 1
        return M, F, C, K


@pytest.fixture(scope="module")
def impact(tmp_path_factory):
    """The coarse flexible wheelset 0.1 ms into a 50 mm flat at 100 km/h, on the co-running track:
    the contact force is changing fast there (the Newton iterations' hardest case in a run)."""
    path = tmp_path_factory.mktemp("integrator") / "flat.toml"
    path.write_text(SCENARIO)
    sc = read_scenario(path)
    wm, state = steady_rolling(build_model(load_body(wheelset_file()), sc), sc.speed)
    h = sc.step
    vdot = initial_acceleration(wm.model, 0.0, state)
    accel = vdot.copy()
    scheme = GeneralizedAlpha(rho_inf=sc.rho_inf, rtol=1e-8)
    for k in range(10):
        result = step(wm.model, k * h, h, state, vdot, accel, scheme)
        state, vdot, accel = result.state, result.vdot, result.accel
    return wm, state, vdot, accel, 10 * h, h


def _scale(state, vdot, h, m):
    scale = np.abs(state.velocity) / h + np.abs(vdot)
    for lo, hi in ((0, 3), (3, 6), (6, 6 + m), (6 + m, scale.size)):
        if hi > lo:
            scale[lo:hi] = np.maximum(scale[lo:hi], 1e-3 * scale[lo:hi].max())
    return scale


@pytest.mark.parametrize("spoil", [0.0, 0.05])
def test_the_stopping_test_keeps_its_tolerance(impact, spoil):
    """A step stopped at rtol = 1e-8 is within that tolerance of the same step iterated to 1e-13,
    component by component (|Δv̇| ≤ rtol (scale + |v̇|)): with the true iteration matrix, and with
    one that makes the chord iterations converge linearly, by about 1/20 each (below
    REFRESH_RATE, so kept), where the test stops on the error it estimates from that rate."""
    wm, state, vdot, accel, t, h = impact
    loose = step(Counting(wm.model, h, spoil, always=True), t, h, state, vdot, accel,
                 GeneralizedAlpha(rho_inf=0.9, rtol=1e-8))
    tight = step(wm.model, t, h, state, vdot, accel, GeneralizedAlpha(rho_inf=0.9, rtol=1e-13, atol=1e-14))
    if spoil:
        assert loose.iterations >= 4
    bound = 1e-8 * (_scale(state, vdot, h, state.q.size) + np.abs(tight.vdot))
    assert np.all(np.abs(loose.vdot - tight.vdot) <= bound)


def test_the_iteration_matrix_is_formed_once_a_step_when_the_iterations_contract(impact):
    """In the impact the chord iterations on the first matrix converge: one evaluation with
    derivatives, the others without."""
    wm, state, vdot, accel, t, h = impact
    counting = Counting(wm.model, h)
    result = step(counting, t, h, state, vdot, accel, GeneralizedAlpha(rho_inf=0.9, rtol=1e-8))
    assert counting.with_derivatives == 1
    assert counting.without == result.iterations - 1 >= 1


def test_a_slowly_contracting_iteration_forms_the_matrix_again(impact):
    """On a first matrix that makes the chord iterations contract by about a half (over
    REFRESH_RATE), the matrix is formed again from the true derivatives, and the step ends where
    the true Newton iteration does, within the tolerance."""
    wm, state, vdot, accel, t, h = impact
    scheme = GeneralizedAlpha(rho_inf=0.9, rtol=1e-8)
    reference = step(wm.model, t, h, state, vdot, accel, scheme)
    counting = Counting(wm.model, h, spoil=1.0)
    result = step(counting, t, h, state, vdot, accel, scheme)
    assert REFRESH_RATE < 0.5
    assert counting.with_derivatives == 2
    bound = 2e-8 * (_scale(state, vdot, h, state.q.size) + np.abs(reference.vdot))
    assert np.all(np.abs(result.vdot - reference.vdot) <= bound)


def test_a_diverging_iteration_is_refused(impact):
    """A matrix that makes the iterations grow (0.3 M for M, each time it is formed) ends in a
    SolverError, not in a step."""
    wm, state, vdot, accel, t, h = impact
    counting = Counting(wm.model, h, spoil=-0.7, always=True)
    with pytest.raises(SolverError, match="did not converge|diverged"):
        step(counting, t, h, state, vdot, accel, dataclasses.replace(GeneralizedAlpha(rho_inf=0.9, rtol=1e-8), max_iter=8))


def test_the_model_without_derivatives_has_the_same_mass_and_forces(impact):
    """A chord iteration's evaluation (no derivatives: the frame's kernel, the contacts, springs
    and track skip theirs) gives the mass matrix and forces of the full one, bit for bit, and the
    same contact readings."""
    wm, state, vdot, accel, t, h = impact
    M, F, C, K = wm.model.evaluate(t, state)
    readings = [c.last for c in wm.contacts]
    M0, F0, C0, K0 = wm.model.evaluate(t, state, derivatives=False)
    assert C0 is None and K0 is None and C.shape == K.shape == M.shape
    assert np.array_equal(M, M0) and np.array_equal(F, F0)
    assert [dataclasses.astuple(c.last) for c in wm.contacts] == [dataclasses.astuple(r) for r in readings]
    assert any(r.force > 0 and r.tangential != (0.0, 0.0, 0.0) for r in readings)
