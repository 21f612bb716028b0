"""Pairs evaluated once in blocks of slots (kernels/pair_blocks.py) against the full-list evaluation.

The block scheme changes which row evaluates a pair and the order of the
force sums, nothing else, so it must reproduce the full list (every pair
from both sides, ``pair_blocks=0``) to rounding, for block counts that do
and do not divide the particle count, on a dense packing with friction,
rolling resistance, two materials and walls; its slot roles must hold
their invariants on polydisperse spheres (several grid levels: partners far
apart in slot order); and its result must not depend on the number of CPU
threads.
"""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from support.packings import random_polydisperse_packing as _packing
from support.paths import REPO



def _simulation(ti_arch, pair_blocks, x, r, velocity, spin, box=7 * 0.99 * 2.0e-3):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=512, gravity=(0.0, 0.0, -9.81), pair_blocks=pair_blocks)
    soft = sim.add_material("soft", 2000.0, 5.0e7, 0.3)
    hard = sim.add_material("hard", 2600.0, 2.0e8, 0.2)
    sim.set_contact(soft, soft, restitution=0.5, friction=0.4, rolling_friction=0.05)
    sim.set_contact(soft, hard, restitution=0.6, friction=0.3, rolling_friction=0.02)
    sim.set_contact(hard, hard, restitution=0.7, friction=0.5)
    materials = np.where(np.arange(len(r)) % 3 == 0, hard, soft)
    for m in (soft, hard):
        pick = materials == m
        sim.add_particles(x[pick], r[pick], m, velocity=velocity[pick], angular_velocity=spin[pick])
    sim.add_box((0, 0, 0), (box, box, box), soft)
    return sim


def _scene():
    """7 × 7 × 7 spheres (radii ±1 %) on a jittered lattice 1 % tighter than touching, in a box as
    tight: about six contacts per sphere from the first step on, for the whole run."""
    rng = np.random.default_rng(12)
    radius = 1.0e-3
    spacing = 0.99 * 2.0 * radius
    grid = (np.arange(7) + 0.5) * spacing
    x = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    x += rng.uniform(-5e-6, 5e-6, x.shape)
    r = radius * rng.uniform(0.99, 1.01, len(x))
    return x, r, rng.normal(0.0, 0.05, (len(r), 3)), rng.normal(0.0, 20.0, (len(r), 3))


def _by_id(sim, key):
    p = sim.particles()
    return p[key][np.argsort(p["id"])]


def _pair_history(sim):
    """{(id_i, id_j): (F_n, F_t, ξ, W)} of the touching pairs, from the slot with i < j."""
    c = sim.contacts()
    ids = sim.particles()["id"]
    out = {}
    for k in np.nonzero(c["j"] >= 0)[0]:
        a, b = int(ids[c["i"][k]]), int(ids[c["j"][k]])
        sign = 1.0 if a < b else -1.0
        out[(min(a, b), max(a, b))] = np.concatenate([[c["normal_force"][k]], sign * c["tangential_force"][k],
                                                      sign * c["tangential_history"][k], [c["work"][k]]])
    return out


@pytest.mark.taichi
@pytest.mark.parametrize("pair_blocks", [5, 16])
def test_block_evaluation_reproduces_the_full_list(ti_arch, pair_blocks):
    from breakdem.kernels.pair_blocks import ROLE_MASK

    x, r, v, w = _scene()
    reference = _simulation(ti_arch, 0, x, r, v, w)
    blocks = _simulation(ti_arch, pair_blocks, x, r, v, w)
    for sim in (reference, blocks):
        sim.step(1)
    assert blocks.G.pair_block_size[None] > 1 and reference.G.pair_block_size[None] == 1
    roles = np.bincount(blocks.L.role.to_numpy()[: blocks.G.total_entries[None]] & ROLE_MASK, minlength=3)
    assert roles.min() > 0, f"the scene must exercise every role (SKIP, OWNER, BOTH): {roles}"
    # forces of one step: the same contacts, summed in another order: round-off of the sums only
    # (seen 2e-16 of the largest force; a sum of ~6 terms may differ by a few ulps)
    for key in ("force", "torque"):
        a, b = _by_id(reference, key), _by_id(blocks, key)
        assert np.abs(a).max() > 0.0
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-14 * np.abs(a).max())
    # 60 steps on: the round-off of the sums grows through the contact dynamics (seen ≤ 1e-12 of the
    # largest value; 1e-10 leaves room for another compiler, far below any physical difference)
    for sim in (reference, blocks):
        sim.step(60)
    for key in ("position", "velocity", "angular_velocity", "normal_work_loading"):
        a, b = _by_id(reference, key), _by_id(blocks, key)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-10 * np.abs(a).max())
    # the pair histories agree in both slots (the owner's copied into the skipped one)
    ha, hb = _pair_history(reference), _pair_history(blocks)
    assert len(ha) > 500 and set(ha) == set(hb)
    keys = sorted(ha)
    a, b = np.array([ha[k] for k in keys]), np.array([hb[k] for k in keys])
    scale = np.abs(a).max(axis=0)  # per quantity: F_n, F_t, ξ, W
    assert np.all(np.abs(b - a) <= 1e-10 * scale), np.abs(b - a).max(axis=0) / scale
    n = blocks.P.n_live[None]
    start = blocks.G.row_start.to_numpy()[: n + 1]
    L = {k: getattr(blocks.L, k).to_numpy()[: start[-1]] for k in ("xi", "tangential_force", "work", "mirror")}
    owner = L["mirror"] >= 0
    assert owner.sum() > 100
    m = L["mirror"][owner]
    np.testing.assert_array_equal(L["xi"][m], -L["xi"][owner])
    np.testing.assert_array_equal(L["tangential_force"][m], -L["tangential_force"][owner])
    np.testing.assert_array_equal(L["work"][m], L["work"][owner])


@pytest.mark.taichi
def test_contact_forces_read_after_a_call_are_those_of_its_last_step(ti_arch):
    """Inside a stepping call the pairs' F_t is not stored (only the last step stores it, as it stores
    the particle forces): one call of 40 steps must give what 40 calls of one step give, bit for bit,
    in the trajectory and in every contact's F_n, F_t, ξ and W."""
    x, r, v, w = _scene()
    runs = [_simulation(ti_arch, 16, x, r, v, w) for _ in range(2)]
    runs[0].step(40)
    for _ in range(40):
        runs[1].step(1)
    for key in ("position", "velocity", "angular_velocity", "force", "normal_work_loading"):
        np.testing.assert_array_equal(_by_id(runs[0], key), _by_id(runs[1], key))
    one_call, steps = _pair_history(runs[0]), _pair_history(runs[1])
    assert len(one_call) > 500 and set(one_call) == set(steps)
    changed = 0
    for pair, values in one_call.items():
        np.testing.assert_array_equal(values, steps[pair])
        changed += np.any(values[1:4] != 0.0)
    assert changed > 500  # (the scene's contacts carry tangential forces: the check is not of zeros)


@pytest.mark.taichi
def test_roles_give_each_pair_one_evaluation_within_a_block(ti_arch):
    from breakdem.kernels.pair_blocks import BOTH, OWNER, ROLE_MASK, SKIP

    x, r = _packing(300, 0.05, 4.0e-4, 4.0e-3, seed=11)  # radii over 10x: partners far apart in slot order
    rng = np.random.default_rng(5)
    sim = _simulation(ti_arch, 7, x, r, rng.normal(0.0, 0.05, (300, 3)), np.zeros((300, 3)), box=0.05)
    sim.step(1)
    n = sim.P.n_live[None]
    size = sim.G.pair_block_size[None]
    assert size == math.ceil(n / 7)
    start = sim.G.row_start.to_numpy()[: n + 1]
    end = sim.G.evaluated_end.to_numpy()[:n]
    partner = sim.L.partner.to_numpy()[: start[-1]]
    role = sim.L.role.to_numpy()[: start[-1]] & ROLE_MASK
    row = np.repeat(np.arange(n), np.diff(start))
    slot = np.arange(start[-1])
    # the slot of the same pair in the partner's row, found here by brute force
    where = {(a, b): k for k, (a, b) in enumerate(zip(row.tolist(), partner.tolist()))}
    mirror = np.array([where[(b, a)] for a, b in zip(row.tolist(), partner.tolist())])
    # the mirror is the same pair seen from the partner's row
    np.testing.assert_array_equal(row[mirror], partner)
    np.testing.assert_array_equal(partner[mirror], row)
    np.testing.assert_array_equal(mirror[mirror], slot)
    # one side owns, the other skips; or both evaluate
    pairs = {(a, b) for a, b in zip(role.tolist(), role[mirror].tolist())}
    assert pairs <= {(OWNER, SKIP), (SKIP, OWNER), (BOTH, BOTH)}
    # the engine links each owner slot to its mirror (what mirror_pair_history copies into)
    engine_mirror = sim.L.mirror.to_numpy()[: start[-1]]
    np.testing.assert_array_equal(engine_mirror[role == OWNER], mirror[role == OWNER])
    assert np.all(engine_mirror[role != OWNER] == -1)
    # a row evaluates its slots before evaluated_end and skips those after
    np.testing.assert_array_equal(role == SKIP, slot >= end[row])
    # an owner writes its partner's reaction sum only within its own block (which runs serially: no
    # two threads write one sum), into a later row of it; the pairs across blocks are evaluated twice
    same = row // size == partner // size
    np.testing.assert_array_equal(role[~same], BOTH)
    assert np.all((row < partner)[role == OWNER]) and np.all(same[role == OWNER])
    assert np.all((row > partner)[role == SKIP])

def test_pair_blocks_must_be_a_non_negative_integer():
    from breakdem.engine.simulation import Simulation

    for bad in (-1, 2.5, True, "16"):
        with pytest.raises(ValueError, match="pair_blocks"):
            Simulation(arch="cpu", pair_blocks=bad)


_DIGEST_SCRIPT = """
import hashlib, sys
sys.path.insert(0, {bench!r})
import numpy as np
from breakdem.engine import backend
backend.init("cpu", "f64")
import bench_settle
sim = bench_settle.build_simulation(12)
sim.step(400)
p = sim.particles()
order = np.argsort(p["id"])
print("digest", hashlib.sha1(np.ascontiguousarray(p["position"][order]).tobytes()).hexdigest(), sim.G.pair_block_size[None])
"""


def test_cpu_result_does_not_depend_on_the_thread_count():
    """Same scene, 1 and 2 threads: bit-identical positions (the sums have one fixed order)."""
    script = _DIGEST_SCRIPT.format(bench=str(REPO / "benchmarks"))
    digests = []
    for threads in ("1", "2"):
        env = dict(os.environ, BREAKDEM_CPU_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, cwd=REPO,
                             timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        line = [s for s in out.stdout.splitlines() if s.startswith("digest")][-1]
        digests.append(line.split()[1:])
    assert int(digests[0][1]) > 1  # blocks in use (1728 particles, 16 blocks)
    assert digests[0] == digests[1]
