"""How the CPU cores wait between the kernels of a stepping call: ``passive`` (default) or ``active``.

Taichi's CPU backend (1.7.4) runs every parallel loop on a pool of worker
threads that sleep on a condition variable between loops, and a stepping
call launches one fused kernel per time step (:mod:`kernels.step`).  On a
virtual machine a core whose threads all sleep halts, and waking it again
goes through the hypervisor, so every step starts late and ends late.
On such a guest the worker threads are idle for a noticeable part of each
step's wall time unless the cores are kept awake (measurements on the
settle scene: benchmarks/results_settle.md, with
``benchmarks/ab_cpu_wait.py`` alternating two simulations in one process).  HPC runtimes avoid this the same way: OpenMP threads spin before
they sleep (``OMP_WAIT_POLICY=active``, ``KMP_BLOCKTIME``), MPI ranks
busy-poll.

``active``: while a stepping call runs (:func:`stepping`), one helper
process per worker thread spins at the ``SCHED_IDLE`` scheduling class,
which Linux runs only on a core that has nothing else to run: it never takes
time from the simulation's threads (or anyone's), it only keeps idle cores
from halting.  Between stepping calls the helpers block in ``select`` and
use no CPU; they exit when the process closes their pipe or ends.  They
touch no simulation data, so results are identical under both policies.
The cost: the idle cores are busy (power, and a shared host's CPU time) for
as long as the simulation steps.

Choose with the environment variable ``BREAKDEM_CPU_WAIT`` (``passive`` or
``active``), ``breakdem run --cpu-wait`` or :func:`set_policy`.  Only the
``cpu`` backend on Linux has helpers; elsewhere ``active`` does nothing.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import subprocess
import sys

from breakdem.engine import backend

POLICIES = ("passive", "active")
ENVIRONMENT_VARIABLE = "BREAKDEM_CPU_WAIT"

# The helper: idle priority, then spin while told to ("1"), block while told to stop ("0"),
# exit when the pipe closes or the parent is gone (checked between spins and every second).
_HELPER = r"""
import os, select, signal, sys
# a terminal's Ctrl-C reaches the whole process group: the run handles it, the helper ends with it
signal.signal(signal.SIGINT, signal.SIG_IGN)
try:
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
except (AttributeError, OSError):
    os.nice(19)
control, parent, spinning = int(sys.argv[1]), os.getppid(), False
while os.getppid() == parent:
    ready, _, _ = select.select([control], [], [], 0.0 if spinning else 1.0)
    if ready:
        word = os.read(control, 64)
        if not word:
            break
        spinning = word.endswith(b"1")
    if spinning:
        for _ in range(20000):
            pass
"""

_policy: str | None = None
_helpers: list[tuple[subprocess.Popen, int]] = []
_depth = 0


def policy() -> str:
    """The policy in force: :func:`set_policy`'s, else ``BREAKDEM_CPU_WAIT``'s, else ``passive``."""
    if _policy is not None:
        return _policy
    value = os.environ.get(ENVIRONMENT_VARIABLE, "passive").strip().lower()
    if value not in POLICIES:
        raise ValueError(f"environment variable {ENVIRONMENT_VARIABLE} must be one of {POLICIES}, got {value!r}")
    return value


def set_policy(value: str | None):
    """Set the policy for this process (``None``: back to the environment variable's)."""
    global _policy
    if value is not None and value not in POLICIES:
        raise ValueError(f"cpu wait policy must be one of {POLICIES}, got {value!r}")
    _policy = value
    if value == "passive":
        shutdown()


def helper_pids() -> list[int]:
    """Process ids of the running helpers (none under ``passive``, before the first active step)."""
    return [process.pid for process, _ in _helpers if process.poll() is None]


def helper_cpu_seconds(pids=None) -> float:
    """CPU time the helpers (or the processes ``pids``) have used [s] (Linux /proc: utime + stime)."""
    total = 0.0
    for pid in helper_pids() if pids is None else pids:
        with contextlib.suppress(OSError):
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def _start_helpers(count: int):
    for _ in range(count):
        read_end, write_end = os.pipe()
        try:
            process = subprocess.Popen([sys.executable, "-c", _HELPER, str(read_end)], pass_fds=(read_end,),
                                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, close_fds=True)
        except OSError as error:
            os.close(write_end)
            shutdown()
            raise RuntimeError(f"{ENVIRONMENT_VARIABLE}=active: could not start a helper process with "
                               f"{sys.executable!r} ({error}); set {ENVIRONMENT_VARIABLE}=passive") from error
        finally:
            os.close(read_end)
        _helpers.append((process, write_end))


def _tell(word: bytes):
    for process, write_end in _helpers:
        if process.poll() is None:
            with contextlib.suppress(OSError):
                os.write(write_end, word)


def shutdown():
    """Stop and reap the helpers (also at exit)."""
    while _helpers:
        process, write_end = _helpers.pop()
        with contextlib.suppress(OSError):
            os.close(write_end)  # the helper reads end-of-file and exits
        try:
            process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


atexit.register(shutdown)


@contextlib.contextmanager
def stepping(arch: str, parallel: bool = True):
    """Around a stepping call: under ``active`` on the ``cpu`` backend, the helpers spin inside it
    (not for steps that run on one thread, ``parallel=False``: no core waits for work then)."""
    global _depth
    active = parallel and arch == "cpu" and sys.platform.startswith("linux") and policy() == "active"
    if not active:
        yield
        return
    if not helper_pids():

        shutdown()
        _start_helpers(backend.cpu_threads())
    _depth += 1
    if _depth == 1:
        _tell(b"1")
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0:
            _tell(b"0")
