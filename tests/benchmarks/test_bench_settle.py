"""The set-up of the settle benchmark (benchmarks/bench_settle.py) is the SPEC's, and a small form runs sanely.

SPEC = benchmarks/settle/SPEC.md, the "settle" scene.  The lattice checks
need no Taichi; the small run (nside = 6, 216 spheres) goes through the
benchmark's own ``build_simulation``/``end_state_figures``/``warm_up``.
"""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree
from support.benchmark_modules import load_benchmark, load_module
from support.paths import BENCHMARKS

GEN_INIT = BENCHMARKS / "settle" / "liggghts" / "gen_init.py"

bench = load_benchmark("bench_settle")


def test_particle_zero_and_sums_match_spec():
    position = bench.lattice_positions(20)
    assert position.shape == (8000, 3)
    # SPEC §3 prints particle 0 with 17 significant digits (repr of the double): the same
    # integer hash and the same double arithmetic give the same bits.
    assert tuple(position[0]) == bench.PARTICLE0
    # The SPEC sums carry 13 significant digits (±5e-11 absolute at 1.68e2); numpy's pairwise sum
    # differs from gen_init's running sum by ~N·eps·|x| = 8000 · 2.2e-16 · 0.04 ≈ 1e-13, so 1e-10 is
    # five times the print rounding and cannot hide a one-particle error (≥ 1e-7 for a jitter bit flip).
    np.testing.assert_allclose(position.sum(axis=0), bench.LATTICE_SUMS[20], rtol=0.0, atol=1e-10)
    # index order p = i + n(j + nk): particle 1 is the +x neighbour, particle n the +y one
    assert position[1, 0] - position[0, 0] == pytest.approx(bench.SPACING, abs=2.0 * bench.JITTER)
    assert position[20, 1] - position[0, 1] == pytest.approx(bench.SPACING, abs=2.0 * bench.JITTER)


def test_nside_40_sums_match_spec():
    # 2.5e-9 at 2.7e3: five times the print rounding (5e-10) of the SPEC's 13 digits
    np.testing.assert_allclose(bench.lattice_positions(40).sum(axis=0), bench.LATTICE_SUMS[40], rtol=0.0,
                               atol=2.5e-9)


def test_box_edge_is_the_exact_double_liggghts_gets():
    # benchmarks/settle/liggghts/README.md: L must be repr(n*2.1e-3), the walls of in.settle sit there
    assert repr(bench.box_edge(20)) == "0.041999999999999996"
    assert repr(bench.box_edge(40)) == "0.08399999999999999"
    assert repr(bench.box_edge(60)) == "0.126"


def test_lattice_is_bit_identical_to_the_reference_generator():
    gen = load_module(GEN_INIT, "settle_gen_init")
    reference = np.array([xyz for _, *xyz in gen.positions(7)])
    assert np.array_equal(bench.lattice_positions(7), reference)


def test_initial_state_has_no_overlap():
    nside = 8
    position = bench.lattice_positions(nside)
    edge = bench.box_edge(nside)
    # SPEC §3: the jitter keeps every gap >= 0 (pairs and walls)
    assert len(cKDTree(position).query_pairs(2.0 * bench.RADIUS)) == 0
    assert position.min() >= bench.RADIUS and position.max() <= edge - bench.RADIUS


def test_lattice_rejects_bad_nside():
    with pytest.raises(ValueError, match="nside"):
        bench.lattice_positions(0)


# the CPU pass only: the benchmark compares CPU throughput (a GPU run is benchmarks/gpu_settle.sh's)
def test_small_settle_run_is_physical_and_warm_up_keeps_the_state(ti_arch):
    from breakdem.engine import backend

    arch, precision = backend.current()
    nside, steps = 6, 1500
    n = nside ** 3
    edge = bench.box_edge(nside)
    g, dt, m = bench.GRAVITY, bench.DT, bench.MASS

    sim = bench.build_simulation(nside, arch, precision)
    sim.dt                           # the set-up (first forces, contact lists) before the step-0 figures
    start = bench.end_state_figures(sim)
    # free fall until the lowest sphere touches the floor: the lattice falls as one, so no pair closes
    first_floor_contact = math.sqrt(2.0 * (sim.particles()["position"][:, 2].min() - bench.RADIUS) / g)
    free_steps = int(0.9 * first_floor_contact / dt)
    assert free_steps >= 10
    sim.step(free_steps)
    t = free_steps * dt
    fall = bench.end_state_figures(sim)
    # velocity Verlet is exact for a constant force, so only rounding remains: 1e-9 relative is
    # ~1e6 ulp in f64 after a few hundred steps; f32 (eps 6e-8, same step count) gets 1e-4
    tol = 1e-9 if precision == "f64" else 1e-4
    assert fall["contacts_per_particle"] == 0.0 and fall["wall_contacts"] == 0
    assert fall["com_z"] == pytest.approx(start["com_z"] - 0.5 * g * t * t, rel=tol)
    assert fall["ke"] == pytest.approx(n * 0.5 * m * (g * t) ** 2, rel=tol)
    assert fall["ke_rot"] == 0.0
    sim.step(steps - free_steps)
    end = bench.end_state_figures(sim)
    x = sim.particles()["position"]
    # the bed has met the floor and started to compact
    assert end["wall_contacts"] >= nside ** 2 // 2
    assert end["contacts_per_particle"] > 0.1
    assert end["com_z"] < fall["com_z"]
    # nothing left the box: Hertz overlaps at these speeds are ~1e-3 r; 1 % of r is the engine's
    # instability scale, so a sphere beyond it has gone through a wall
    assert x.min() > 0.99 * bench.RADIUS and x.max() < edge - 0.99 * bench.RADIUS
    # energy: contacts dissipate and store elastic energy >= 0, so the kinetic energy cannot exceed
    # the potential energy released (no background damping, no other source)
    released = n * m * g * (start["com_z"] - end["com_z"])
    assert 0.0 < end["ke"] + end["ke_rot"] < released

    # the benchmark compiles on a throwaway simulation first; the measured one must start from the
    # SPEC state and follow exactly the same trajectory (same kernels, same numbers: bit-identical)
    del sim
    bench.warm_up(nside, steps=20, arch=arch, precision=precision)
    again = bench.build_simulation(nside, arch, precision)
    again.dt
    assert bench.end_state_figures(again) == start
    again.step(free_steps)
    again.step(steps - free_steps)
    assert bench.end_state_figures(again) == end

    # the memory figure of the report: every field of the engine's containers, counted from the
    # fields' shapes and types, equals the bytes of their contents read back
    read_back = sum(getattr(getattr(again, name), field_name).to_numpy().nbytes
                    for name in bench_engine_containers() for field_name in getattr(again, name).group.names)
    assert bench.engine_field_mib(again) * 2 ** 20 == read_back
    assert read_back > n * 3 * 8  # (at least the positions)


def bench_engine_containers():
    from breakdem.engine.state import CONTAINERS

    return CONTAINERS


def test_report_of_cpu_and_gpu_runs_side_by_side(tmp_path):
    """Records of two cpu runs (2 threads; one in the older record form with arch "cpu"), a GPU run
    and a LIGGGHTS run: one summary row per configuration, the GPU one labelled by its backend, and
    a ratio for both breakdem rows."""
    figures = dict(contacts_per_particle=0.9, wall_contacts=1800, com_z=0.04, ke=8e-3, ke_rot=1e-4)
    common = dict(phase="early", n=64000, steps=bench.TIMED_STEPS, thermo=[], **figures)
    runs = [dict(common, code="breakdem", arch="x64", threads=2, rep=1, loop_time_s=20.0, compile_warmup_s=30.0,
                 diagnostics_s=0.1, peak_rss_mib=900.0, engine_field_mib=300.0),
            dict(common, code="breakdem", arch="cpu", threads=2, rep=2, loop_time_s=22.0, compile_warmup_s=10.0,
                 diagnostics_s=0.1, peak_rss_mib=900.0),
            dict(common, code="breakdem", arch="cuda", threads=None, rep=1, loop_time_s=1.0, compile_warmup_s=9.0,
                 diagnostics_s=0.1, peak_rss_mib=1500.0, engine_field_mib=300.0),
            dict(common, code="LIGGGHTS", ranks=2, rep=1, loop_time_s=16.0)]
    summary = bench.summarise(runs)
    assert [(s["code"], s["arch"], s.get("threads", s.get("ranks")), s["samples"]) for s in summary] == [
        ("LIGGGHTS", "mpi", 2, 1), ("breakdem", "cpu", 2, 2), ("breakdem", "cuda", None, 1)]
    ratios = {r["breakdem_arch"]: r["throughput_ratio"] for r in bench.ratios(summary)}
    assert ratios == pytest.approx({"cpu": 16.0 / 21.0, "cuda": 16.0})  # (median of 20 and 22 s)
    doc = {"date": "-", "command": "-", "summary": summary, "ratios": bench.ratios(summary), "runs": runs,
           "machine": dict(cpu_model="-", cpus=2, taichi="-", breakdem_commit="-", gpu="NVIDIA H100, 81559 MiB",
                           engine_files_modified_in_working_tree=[])}
    bench.write_report(doc, tmp_path / "report.md")
    report = (tmp_path / "report.md").read_text()
    assert "backend cpu, cuda (NVIDIA H100, 81559 MiB)" in report
    assert "| early | 64000 | breakdem | cuda | 1 | 1.000 (1.000..1.000) | 256.00 |" in report
    assert "| early | 64000 | cuda | 2 | 16.00 |" in report and "| early | 64000 | 2 | 2 | 0.76 |" in report
