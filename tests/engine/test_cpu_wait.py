"""The CPU wait policy (breakdem/engine/cpu_wait.py): helpers spin at idle priority inside stepping calls only.

Checks that the helpers exist under ``active`` only, run at the SCHED_IDLE
class, use CPU while a stepping call runs and (almost) none outside one,
exit when the policy goes back to ``passive``, and that the policy does not
change a simulation's result (it touches no simulation data: bit for bit).
"""

import os
import sys
import time

import numpy as np
import pytest

from breakdem.engine import cpu_wait
from support.paths import SCENES

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the helpers are Linux processes")


@pytest.fixture
def policy_reset():
    yield
    cpu_wait.set_policy(None)
    cpu_wait.shutdown()


def test_the_policy_comes_from_the_environment_and_bad_values_are_refused(monkeypatch, policy_reset):
    cpu_wait.set_policy(None)
    monkeypatch.delenv(cpu_wait.ENVIRONMENT_VARIABLE, raising=False)
    assert cpu_wait.policy() == "passive"
    monkeypatch.setenv(cpu_wait.ENVIRONMENT_VARIABLE, "Active")
    assert cpu_wait.policy() == "active"
    monkeypatch.setenv(cpu_wait.ENVIRONMENT_VARIABLE, "spin")
    with pytest.raises(ValueError, match="BREAKDEM_CPU_WAIT.*'spin'"):
        cpu_wait.policy()
    cpu_wait.set_policy("passive")  # an explicit choice overrides the environment
    assert cpu_wait.policy() == "passive"
    with pytest.raises(ValueError, match="one of"):
        cpu_wait.set_policy("busy")


@pytest.mark.taichi
def test_a_simulation_refuses_a_bad_policy_before_it_steps(ti_arch, monkeypatch, policy_reset):
    from breakdem.engine.simulation import Simulation

    cpu_wait.set_policy(None)
    monkeypatch.setenv(cpu_wait.ENVIRONMENT_VARIABLE, "sometimes")
    with pytest.raises(ValueError, match="BREAKDEM_CPU_WAIT"):
        Simulation(arch=ti_arch)


@linux_only
def _idle_cpu_seconds():
    """Idle time of all cores since boot [s] (/proc/stat: idle + iowait)."""
    fields = open("/proc/stat").readline().split()[1:]
    return (int(fields[3]) + int(fields[4])) / os.sysconf("SC_CLK_TCK")


def test_active_helpers_spin_at_idle_priority_inside_stepping_only(policy_reset):
    cpu_wait.set_policy("passive")
    with cpu_wait.stepping("cpu"):
        assert cpu_wait.helper_pids() == []  # passive: no helper processes at all
    cpu_wait.set_policy("active")
    with cpu_wait.stepping("vulkan"):
        assert cpu_wait.helper_pids() == []  # only the cpu backend's threads wait on cores
    with cpu_wait.stepping("cpu"):
        pids = cpu_wait.helper_pids()
        from breakdem.engine import backend
        assert len(pids) == backend.cpu_threads()
        time.sleep(0.3)  # (helpers starting up)
        assert all(os.sched_getscheduler(pid) == os.SCHED_IDLE for pid in pids)
        # this process idles: the helpers take the cores nobody else wants.  Other processes
        # (CI runs one pytest process per core) may keep every core busy: a window in which the
        # cores were neither idle nor spun on says nothing, and up to 10 are tried
        for _ in range(10):
            before, idle_before = cpu_wait.helper_cpu_seconds(pids), _idle_cpu_seconds()
            time.sleep(0.6)
            spinning = cpu_wait.helper_cpu_seconds(pids) - before
            idle = _idle_cpu_seconds() - idle_before
            assert not (idle >= 0.3 and spinning < 0.1), (idle, spinning)   # idle cores left idle
            if spinning >= 0.2:
                break
        else:
            pytest.skip(f"every core was busy with other processes in 10 windows of 0.6 s "
                        f"(helpers spun {spinning:.3f} s in the last)")
    time.sleep(0.3)  # (a helper finishes its current spin, ≈ 1 ms)
    before = cpu_wait.helper_cpu_seconds(pids)
    time.sleep(0.6)
    waiting = cpu_wait.helper_cpu_seconds(pids) - before
    # 0.6 s of idle cores: a spinning helper gets most of one (≥ 0.2 s allows for a busy host);
    # a waiting one blocks in select (a wake-up a second: ≤ 1 clock tick of 10 ms each)
    assert spinning >= 0.2, spinning
    assert waiting <= 0.03, waiting
    processes = [p for p, _ in cpu_wait._helpers]
    cpu_wait.set_policy("passive")
    assert cpu_wait.helper_pids() == []
    assert all(p.poll() is not None for p in processes)  # reaped, not left behind


def falling_spheres(arch):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=arch, capacity=8)
    rock = sim.add_material("rock", density=2650.0, young_modulus=1.0e8, poisson_ratio=0.25)
    sim.set_contact(rock, rock, restitution=0.5, friction=0.5)
    sim.add_particles(np.array([[0.0, 0.0, 1.2e-3], [0.2e-3, 0.1e-3, 3.4e-3], [-0.1e-3, 0.3e-3, 5.6e-3]]),
                      1.0e-3, rock)
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), rock)
    return sim


def test_the_policy_does_not_change_a_result(ti_arch, policy_reset):
    # (not in the vulkan pass: the policy acts on the cpu backend only, and 3000 steps take minutes on lavapipe)
    runs = {}
    for policy in ("passive", "active"):
        cpu_wait.set_policy(policy)
        sim = falling_spheres(ti_arch)
        sim.step(3000)  # spheres hit the plane and each other: contacts, history, rebuilds
        runs[policy] = sim.particles()
    for name in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(runs["passive"][name], runs["active"][name])
    assert runs["active"]["position"][:, 2].min() < 1.0e-3  # the lowest sphere reached the plane


@linux_only
def test_helpers_that_cannot_start_give_a_clear_error(monkeypatch, policy_reset):
    cpu_wait.set_policy("active")
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    with pytest.raises(RuntimeError, match="BREAKDEM_CPU_WAIT=active.*nonexistent.*passive"):
        with cpu_wait.stepping("cpu"):
            pass
    assert cpu_wait.helper_pids() == [] and cpu_wait._helpers == []  # nothing half-started left behind


def test_the_run_command_sets_the_policy(monkeypatch, tmp_path, policy_reset):
    """``breakdem run --cpu-wait active`` is the policy the run steps under (over the environment's)."""
    import types

    from breakdem.run import runner
    from breakdem.cli import main

    seen = {}

    def run_loaded_scene(scene, scene_dir, **options):
        seen["policy"] = cpu_wait.policy()
        return types.SimpleNamespace(interrupted=False, already_complete=False, steps=0, time=0.0,
                                     stop_reason="test", directory=tmp_path)

    monkeypatch.setattr(runner, "run_loaded_scene", run_loaded_scene)
    monkeypatch.setenv(cpu_wait.ENVIRONMENT_VARIABLE, "passive")
    scene = str(SCENES / "drop_weight_single.toml")
    assert main(["run", scene, "--quiet", "--cpu-wait", "active"]) == 0
    assert seen["policy"] == "active"
    assert main(["run", scene, "--quiet"]) == 0  # no option: the environment's
    assert seen["policy"] == "passive"


def test_the_run_command_refuses_a_bad_policy_before_anything_runs(tmp_path):
    import subprocess

    scene = SCENES / "drop_weight_single.toml"
    code = ("import sys; from breakdem.cli import main; rc = main(['run'] + sys.argv[1:]); "
            "assert 'taichi' not in sys.modules, 'taichi was imported'; sys.exit(rc)")
    env = dict(os.environ, **{cpu_wait.ENVIRONMENT_VARIABLE: "spin"})
    result = subprocess.run([sys.executable, "-c", code, str(scene), "--out", str(tmp_path / "out")],
                            capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 2, result.stderr
    assert "BREAKDEM_CPU_WAIT must be one of ('passive', 'active'), got 'spin'" in result.stderr
    assert not (tmp_path / "out").exists()
