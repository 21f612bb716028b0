"""Cost of the parts of the fused step on the settle scene (SPEC §3 lattice), in CPU time per particle.

Steps the scene to step ``pre``, then times, in one process and interleaved
(5 rounds of ``reps`` launches each, process CPU time, min and median):
the whole fused kernel (FINISH mode), the pair-contact loop alone, the
wall loop alone (with the far-wall mask of the last rebuild, and with it
cleared: every wall evaluated), the integration alone, an empty particle
loop and one host read of the rebuild flag.  The part kernels are copies of
the fused loop's pieces; they overwrite force/torque and advance the state,
so the simulation is thrown away afterwards.

    BREAKDEM_CPU_THREADS=1 python benchmarks/profile_step.py NSIDE PRE [REPS]
    (PROFILE_STATE=file.npz: start from that engine state of step PRE instead of stepping there)
    e.g. 30 2000 (N = 27000, early), 20 30000 100 (N = 8000, dense)
"""
import os, sys, time
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BREAKDEM_CPU_THREADS", "1")
import taichi as ti
from breakdem.engine import backend
backend.init("cpu", "f64")
import bench_settle as bs
from breakdem.kernels.pair_contacts import pair_contact_forces
from breakdem.kernels.pair_blocks import BLOCK_WORKERS, ITERATIONS_PER_WORKER, block_count
from breakdem.kernels.wall_contacts import wall_contact_forces
from breakdem.kernels.integrate import finish_kick, kick_and_drift
from breakdem.kernels import step as ks

@ti.func
def pair_part(P: ti.template(), G: ti.template(), L: ti.template(), T: ti.template(), C: ti.template(), i, parity, uh):
    f, t, r, w, _ = pair_contact_forces(P, G, L, T, C, i, parity, uh, 1)
    P.force[i] = f
    P.torque[i] = t


@ti.kernel
def k_pair(P: ti.template(), G: ti.template(), L: ti.template(), T: ti.template(), C: ti.template(), parity: ti.i32, uh: ti.i32):
    # the step's loop structure (kernels/step.py, kernels/pair_blocks.py): blocks of one slot in
    # parallel, or blocks of rows claimed from the counter and evaluated serially
    n = P.n_live[None]
    size = ti.max(1, G.pair_block_size[None])
    single = ti.select(size == 1, n, 0)
    for i in range(single):
        pair_part(P, G, L, T, C, i, parity, uh)
    count = ti.select(size == 1, 0, block_count(n, size))
    G.next_block[None] = 0
    for k in range(BLOCK_WORKERS * ITERATIONS_PER_WORKER):
        if k % ITERATIONS_PER_WORKER == 0:
            block = ti.atomic_add(G.next_block[None], 1)
            while block < count:
                for i in range(block * size, ti.min(block * size + size, n)):
                    pair_part(P, G, L, T, C, i, parity, uh)
                block = ti.atomic_add(G.next_block[None], 1)

@ti.kernel
def k_wall(P: ti.template(), S: ti.template(), H: ti.template(), T: ti.template(), C: ti.template(), parity: ti.i32, uh: ti.i32, M: ti.template()):
    for i in range(P.n_live[None]):
        f, t, r, w, _ = wall_contact_forces(P, S, H, T, C, i, parity, uh, M, 0.0)
        P.force[i] = f
        P.torque[i] = t

@ti.kernel
def k_int(P: ti.template(), C: ti.template(), parity: ti.i32, step: ti.i32):
    for i in range(P.n_live[None]):
        finish_kick(P, C, i, parity)
        kick_and_drift(P, C, i, 1 - parity, step + 1)

@ti.kernel
def k_empty(P: ti.template()):
    for i in range(P.n_live[None]):
        P.max_overlap_ratio[i] = 0.0

nside = int(sys.argv[1]); pre = int(sys.argv[2]); reps = int(sys.argv[3]) if len(sys.argv) > 3 else 200
state = os.environ.get("PROFILE_STATE")  # an engine state of step PRE (e.g. from ab_step.py's cache)
sim = bs.build_simulation(nside)
sim.step(1)
if state:
    import numpy as np
    with np.load(state) as data:
        sim.load_state(dict(data))
    sim.step(1)
elif pre:
    sim.step(pre)
n = nside**3
P, G, L, S, H, T, C, M = sim.P, sim.G, sim.L, sim.S, sim.H, sim.T, sim.C, sim.M
p = sim.state.parity
rigid = sim._has_rigid_bodies()
def full():
    ks.compute_forces_and_advance(P, G, L, S, H, T, C, p, 10**6, ks.FINISH, rigid, M, False, ks.NO_BREAKAGE, ks.NO_BREAKAGE)
tests = {
  "full(FINISH)": full,
  "pair(uh=1)": lambda: k_pair(P, G, L, T, C, p, 1),
  "pair(uh=0)": lambda: k_pair(P, G, L, T, C, p, 0),
  "wall(uh=1)": lambda: k_wall(P, S, H, T, C, p, 1, M),
  "integrate": lambda: k_int(P, C, p, 10**6),
  "empty": lambda: k_empty(P),
  "read flag": lambda: C.rebuild_needed[None],
}
import numpy as np
far_built = H.far.to_numpy(); far_zero = np.zeros_like(far_built)
pre_hook = {"full far=0": lambda: H.far.from_numpy(far_zero)}
tests["full far=0"] = full
tests["wall far=0"] = tests["wall(uh=1)"]
pre_hook["wall far=0"] = pre_hook["full far=0"]
for f in tests.values(): f(); ti.sync()
res = {k: [] for k in tests}
for rep in range(5):
    for k, f in tests.items():
        pre_hook.get(k, lambda: H.far.from_numpy(far_built))()
        ti.sync(); t0 = time.process_time(); w0 = time.perf_counter()
        for _ in range(reps): f()
        ti.sync()
        res[k].append((time.process_time() - t0) / reps * 1e6)
cs = sim.contacts(); npair = int((cs["j"] >= 0).sum())
print(f"N={n} pre={pre} list entries={G.total_entries[None]} ({G.total_entries[None]/n:.2f}/p) pair contacts={npair} ({2*npair/n:.2f}/p) threads={os.environ['BREAKDEM_CPU_THREADS']}")
for k, v in res.items():
    v.sort()
    print(f"{k:14s} cpu us/call min {v[0]:8.1f} med {v[2]:8.1f}  ns/particle {v[0]*1e3/n:6.1f}")
