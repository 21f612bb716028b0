"""float32 against float64: when single precision is accurate enough, and when it fails.

A rock-like impact (E = 5e10 Pa, r = 1 mm, 0.5 m/s head-on, dt = t_c/100
≈ 5.6e-8 s): per step a particle moves v dt ≈ 2.8e-8 m.  Near the origin f32
resolves that and the peak force matches Hertz within 0.2 %; 0.5 m from the
origin the f32 spacing of coordinates (0.5 m × 2^-24 ≈ 3e-8 m) swallows the step,
and the impact comes out > 5 % wrong (never happens at all with dt = t_c/400).  So: f64 is the default, and f32 is only
for soft materials / large steps where v dt ≫ |x| × 6e-8 and δ ≫ |x| × 6e-8.
Runs in a subprocess because the precision is fixed when Taichi starts.
"""

import json
import os
import subprocess
import sys

import pytest

SCRIPT = r'''
import json, math
from breakdem.engine.simulation import Simulation
from breakdem.contact.timestep import hertz_contact_duration, hertz_peak_overlap
E, nu, rho, R, v = 5.0e10, 0.25, 2700.0, 0.001, 0.5
m = 4 / 3 * math.pi * R ** 3 * rho
Y, Re, me = E / (2 * (1 - nu ** 2)), R / 2, m / 2
tc = hertz_contact_duration(Y, Re, me, 2 * v)
F = 4 / 3 * Y * math.sqrt(Re) * hertz_peak_overlap(Y, Re, me, 2 * v) ** 1.5
out = {}
for offset in (0.0, 0.5):
    sim = Simulation(arch="cpu", precision="f32", capacity=4, gravity=(0, 0, 0), dt=tc / 100)
    rock = sim.add_material("rock", rho, E, nu)
    sim.set_contact(rock, rock, restitution=1.0)
    gap = 2 * v * tc / 100
    sim.add_particles([[offset - R - gap / 2, 0, 0], [offset + R + gap / 2, 0, 0]], R, rock,
                      velocity=[[v, 0, 0], [-v, 0, 0]])
    peak, steps = 0.0, 0
    for _ in range(300):
        sim.step(1)
        c = sim.contacts()
        if len(c["i"]):
            steps += 1
            peak = max(peak, float(c["normal_force"].max()))
        elif steps:
            break
    out[str(offset)] = peak / F
print("RESULT", json.dumps(out))
'''


@pytest.mark.taichi
@pytest.mark.slow
def test_f32_is_accurate_near_the_origin_and_fails_far_from_it(ti_arch):
    if ti_arch != "cpu":
        pytest.skip("the subprocess runs on the CPU")
    env = dict(os.environ, BREAKDEM_CPU_THREADS="1")
    run = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=600)
    line = [ln for ln in run.stdout.splitlines() if ln.startswith("RESULT")]
    assert line, run.stdout + run.stderr
    ratio = json.loads(line[0].split(" ", 1)[1])
    assert ratio["0.0"] == pytest.approx(1.0, abs=2e-3)  # within 0.2 %: sampled every t_c/100, (π/100)²/2 = 5e-4
    # 0.5 m away the drift x += v dt is rounded to the f32 spacing there: the impact is wrong by > 5 %
    # (17 % in the run recorded with this test; at dt = t_c/400 the spheres never meet at all)
    assert abs(ratio["0.5"] - 1.0) > 0.05
