"""The reduction pipeline's handling of the assembled model it is given."""

import dataclasses
import gc
import weakref

import numpy as np
import pytest

from conftest import reference_cylinder
from fe.assembly import assemble
from fe.materials import STEEL
from reduction import inertia_relief
from reduction.pipeline import ReductionOptions, reduce_model


def _model():
    """A model of the reference cylinder of its own (the suite's cached one stays referenced)."""
    return assemble(reference_cylinder(0.06), STEEL)


OPTIONS = ReductionOptions(method="irm", n_modes=6, interfaces=("top:end_top:rbe3",), default_interfaces=False,
                           check_modes=0)


def _watch_factorisations(monkeypatch, assembled_stiffness):
    """Record, at every factorisation the pipeline makes (the one of K on a 3-2-1 support that
    its eigen and static solves share) and at the first solve with it, whether the assembled K
    is still alive."""
    alive, solved = [], []
    factorize = inertia_relief.factorize
    solve_block = inertia_relief.InertiaRelief._solve_block

    def watched(*args, **kwargs):
        gc.collect()
        alive.append(assembled_stiffness() is not None)
        solved.append(None)
        return factorize(*args, **kwargs)

    def watched_solve(self, F):
        if solved and solved[-1] is None:
            gc.collect()
            solved[-1] = assembled_stiffness() is not None
        return solve_block(self, F)

    monkeypatch.setattr(inertia_relief, "factorize", watched)
    monkeypatch.setattr(inertia_relief.InertiaRelief, "_solve_block", watched_solve)
    return alive, solved


def test_a_handed_over_model_drops_its_stiffness_once_it_is_factorised(monkeypatch):
    """An RBE3 coupling is a change of variables, so the factor is of the assembled K: a
    handed-over model's K is gone by the first solve; with an RBE2 the coupled K is factored, and
    the assembled one is gone before that."""
    for options in (OPTIONS, dataclasses.replace(OPTIONS, interfaces=("top:end_top:rbe2",))):
        fem = _model()
        stiffness = weakref.ref(fem.K)
        alive, solved = _watch_factorisations(monkeypatch, stiffness)
        handed = [fem]
        del fem
        body = reduce_model(handed, STEEL, options)
        rbe2 = options is not OPTIONS
        assert handed == [] and alive == [not rbe2] and solved == [False]
        # and the same body as from a model the caller keeps
        fem = _model()
        kept = reduce_model(fem, STEEL, options)
        assert fem.K is not None
        assert np.array_equal(kept.eigenvalues, body.eigenvalues)
        assert body.parameters["support_dofs_in"] == ("coupled" if rbe2 else "full")
        monkeypatch.undo()


def test_a_kept_model_and_a_full_field_keep_the_stiffness(monkeypatch):
    fem = _model()
    stiffness = weakref.ref(fem.K)
    alive, solved = _watch_factorisations(monkeypatch, stiffness)
    reduce_model(fem, STEEL, OPTIONS)
    handed = [fem]
    del fem
    body = reduce_model(handed, STEEL, dataclasses.replace(OPTIONS, full_field=True))
    assert alive == [True, True] and solved == [True, True]
    assert body.full_field.stiffness.shape == (body.n_dofs, body.n_dofs)


def test_a_list_of_other_than_one_model_is_refused():
    with pytest.raises(ValueError, match="list of one"):
        reduce_model([], STEEL, OPTIONS)


def test_the_static_check_takes_the_attachment_solves_for_the_interface_loads(monkeypatch):
    """The full model's deflection at each interface DOF under its own unit load comes from the
    attachment modes' solves (irm), and the other static loads' from the block solves shared with
    them, instead of solves of their own: the same figures as solving each load again. The factor
    is freed once they are solved, before the orthogonalisation (its products held the peak)."""
    from reduction import pipeline

    original_loads, original_orthogonalise = pipeline._static_loads, pipeline.orthogonalise
    seen = {}

    class Recorded(pipeline.InertiaRelief):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            seen["relief"] = self

        def close(self):
            if "fresh" not in seen:  # every static load solved again, before the factor goes
                seen["fresh"] = self.solve(seen["static"].loads)
            super().close()

    def loads(*args):
        seen["static"] = original_loads(*args)
        return seen["static"]

    def orthogonalise(*args, **kwargs):
        seen["freed_before"] = not seen["relief"].factor._factored
        return original_orthogonalise(*args, **kwargs)

    monkeypatch.setattr(pipeline, "InertiaRelief", Recorded)
    monkeypatch.setattr(pipeline, "_static_loads", loads)
    monkeypatch.setattr(pipeline, "orthogonalise", orthogonalise)
    body = reduce_model(_model(), STEEL, OPTIONS)
    assert seen["freed_before"] and len(body.static) == 6
    F = seen["static"].loads
    fresh = np.einsum("ik,ik->k", F, seen["fresh"])
    for pair, full in zip(body.static, fresh):
        assert pair.full == pytest.approx(full, rel=1e-10)


def test_the_benchmarks_baseline_settings_reduce_a_coupled_model_as_the_default_does():
    """ARPACK (scipy eigsh) and one solve per load, the benchmark's baseline, on a model whose
    coupled K and M are kept as their parts (an RBE3): the frequencies of block Lanczos (whose
    search stops at a Lanczos residual of 3e-4: 4e-6 apart at most here, in the highest vectors)."""
    default = reduce_model(_model(), STEEL, OPTIONS)
    baseline = reduce_model(_model(), STEEL, dataclasses.replace(OPTIONS, eigen_method="arpack", rhs_block=1))
    assert np.abs(baseline.frequencies_hz / default.frequencies_hz - 1).max() < 2e-5
