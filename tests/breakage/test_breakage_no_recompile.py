"""Breakage inside a run compiles nothing and allocates nothing once its kernels have run once.

The bundled drop-weight campaign (small form: 12 tests whose particles break at different
times): after the first replacement, every later one (more fragments added, parents removed,
set-ups, the neighbour list rebuilt) instantiates no kernel and creates no field tree, because
the particle capacity (``breakage.max_particles``) is allocated up front and the neighbour list
and the breakage state grow only by doubling.  CPU backend (the scene's).
"""

import pytest

from support.paths import SCENES

pytestmark = pytest.mark.taichi


def test_later_breakage_events_instantiate_no_kernel_and_allocate_no_tree(ti_arch, monkeypatch):
    if ti_arch != "cpu":
        pytest.skip("the scene's backend (cpu)")
    from taichi.lang import kernel_impl

    from breakdem.kernels import field_group
    from breakdem.run.build import build_simulation
    from breakdem.scene import load_scene

    counts = {"instantiations": 0, "trees": 0}
    compiled = []   # kernel names, in the order they were instantiated
    materialize = kernel_impl.Kernel.materialize
    finalize = field_group.FieldGroup.finalize

    def counting_materialize(self, key=None, args=None, arg_features=None):
        before = len(self.compiled_kernels)
        result = materialize(self, key, args, arg_features)
        counts["instantiations"] += len(self.compiled_kernels) - before
        if len(self.compiled_kernels) > before:
            compiled.append(self.func.__name__)
        return result

    def counting_finalize(self):
        counts["trees"] += 1
        return finalize(self)

    monkeypatch.setattr(kernel_impl.Kernel, "materialize", counting_materialize)
    monkeypatch.setattr(field_group.FieldGroup, "finalize", counting_finalize)
    built = build_simulation(load_scene(SCENES / "drop_weight_campaign.toml", small=True))
    built.launch_striker()
    sim, breakage = built.sim, built.breakage
    while not breakage.event_log and sim.time < 1e-3:
        breakage.step(50)
    assert breakage.event_log, "seed 1 breaks a particle before 1 ms"
    breakage.step(50)   # the set-up after the first replacement
    after_first = dict(counts)
    first = len(compiled)
    events = len(breakage.event_log)
    capacity = sim.capacity
    while sim.time < 1e-3:
        breakage.step(200)
    assert len(breakage.event_log) >= events + 2, "more particles break later (seed 1)"
    assert sim.capacity == capacity
    assert counts == after_first, f"instantiated after the first replacement: {compiled[first:]}"
