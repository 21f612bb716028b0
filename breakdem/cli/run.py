"""``breakdem validate SCENE`` and ``breakdem run SCENE``.

Exit status: 0 done (or, with ``--resume``, the run was already complete);
1 the run failed while it ran (the error is printed, its folder's
``status.json`` holds the details and the last good checkpoint stays); 2 the
scene (or a --set, or the output folder) has problems, listed on stderr,
nothing ran; 130 interrupted by Ctrl-C, 143 by SIGTERM (the output so far
is complete and can be resumed with ``--resume DIR``).
"""

from __future__ import annotations

import argparse
import contextlib
import pathlib
import signal
import sys

EXIT_RUN_FAILED = 1
EXIT_SCENE_ERROR = 2
EXIT_SIGNAL_BASE = 128   # interrupted: 128 + the signal (130 Ctrl-C, 143 SIGTERM), as shells report it


def add_validate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene file (TOML), see scenes/README.md")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override one value, e.g. --set stop.duration_s=1e-3 (repeatable)")
    parser.set_defaults(func=validate_command)


def validate_command(args) -> int:
    """Check a scene file in both its forms: the schema, its references, the placement of its
    particles and their physical plausibility (breakdem.scene.plausibility); run nothing."""
    from breakdem.scene import check_file

    found = check_file(args.scene, args.overrides)
    for warning in found.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if found.problems:
        count = len(found.problems)
        print(f"{count} problem{'s' if count != 1 else ''} in the scene file:", file=sys.stderr)
        for problem in found.problems:
            print(f"  {problem}", file=sys.stderr)
        return EXIT_SCENE_ERROR
    scene = found.scene
    if scene.campaign is not None:
        c = scene.campaign
        held = (f"a {c.test.replace('_', '-')} campaign of {found.particle_count} tests "
                f"({len(c.size_classes)} size class(es) x {len(c.specific_energies)} energies x {c.replicates}, "
                f"{c.impacts} impact(s) each)")
    else:
        held = f"{found.particle_count} particles, {len(scene.geometry)} geometry bodies"
    print(f"{args.scene}: OK: scene {scene.name!r}, {held}, {len(scene.materials)} materials")
    return 0


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", nargs="?", help="scene file (TOML); not needed with --resume")
    parser.add_argument("--out", help="output folder (default: the scene's output.directory, "
                                      "else runs/<scene name>)")
    parser.add_argument("--arch", choices=("cpu", "gpu", "auto"),
                        help="backend, overriding the scene's simulation.backend")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override one value, e.g. --set stop.duration_s=1e-3 (repeatable)")
    parser.add_argument("--small", action="store_true",
                        help="run the scene's small (CI-sized) form: its [small] set overrides")
    parser.add_argument("--resume", metavar="DIR",
                        help="continue the interrupted run in DIR from its last checkpoint "
                             "(a complete run is reported and left as it is)")
    parser.add_argument("--overwrite", action="store_true",
                        help="clear the output folder first when it holds a run (without it, a "
                             "non-empty --out is refused)")
    from breakdem.engine.cpu_wait import POLICIES  # (standard library only: no taichi import here)

    parser.add_argument("--cpu-wait", choices=POLICIES,
                        help="how idle cores wait between the step kernels on the cpu backend, overriding "
                             "BREAKDEM_CPU_WAIT (default passive; active: faster on virtual machines, "
                             "keeps the cores busy while stepping; see README, CPU threads)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.set_defaults(func=run_command)


@contextlib.contextmanager
def _ctrl_c_held():
    """A Ctrl-C during the block is raised as KeyboardInterrupt when the block ends.

    Importing the engine imports Taichi, whose own imports swallow a
    KeyboardInterrupt raised inside them (bare ``except:``): the interrupt would
    be lost and the run would go on.  An ignored SIGINT stays ignored.
    """
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN or previous is None:
        yield
        return
    caught = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def _log_to_stderr(quiet: bool) -> None:
    """breakdem's log (scene warnings, capacity growth) as ``breakdem: ...`` lines on stderr:
    from INFO, or from WARNING with --quiet."""
    import logging

    class Stderr(logging.StreamHandler):
        """Writes to the sys.stderr of the moment (it may be replaced after the handler is made)."""

        stream = property(lambda self: sys.stderr, lambda self, value: None)

    logger = logging.getLogger("breakdem")
    if not any(getattr(h, "_breakdem_cli", False) for h in logger.handlers):
        handler = Stderr()
        handler.setFormatter(logging.Formatter("breakdem: %(message)s"))
        handler._breakdem_cli = True
        logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet else logging.INFO)


def run_command(args) -> int:
    from breakdem.scene import SceneError, load_scene

    if not args.scene and not args.resume:
        print("breakdem run: give a scene file, or --resume DIR", file=sys.stderr)
        return EXIT_SCENE_ERROR
    if args.resume:
        given = [option for option, value in (("a scene file", args.scene), ("--set", args.overrides),
                                              ("--small", args.small), ("--arch", args.arch),
                                              ("--out", args.out), ("--overwrite", args.overwrite)) if value]
        if given:
            print(f"breakdem run: --resume DIR continues the run as it was set up (run.json); "
                  f"{', '.join(given)} cannot change it: start a new run instead", file=sys.stderr)
            return EXIT_SCENE_ERROR
    _log_to_stderr(quiet=args.quiet)
    from breakdem.engine import cpu_wait
    try:
        cpu_wait.set_policy(args.cpu_wait)   # (None: BREAKDEM_CPU_WAIT's, checked here before anything runs)
        cpu_wait.policy()
    except ValueError as exc:
        print(f"breakdem run: {exc}", file=sys.stderr)
        return EXIT_SCENE_ERROR
    scene = None
    if not args.resume:
        # the scene is checked before the engine (and Taichi) is imported: a bad file is
        # reported at once
        try:
            scene = load_scene(args.scene, args.overrides, small=args.small)
        except SceneError as exc:
            print(str(exc), file=sys.stderr)
            return EXIT_SCENE_ERROR
    with _ctrl_c_held():
        from breakdem.output.run_folder import FolderInUse
        from breakdem.run import runner
    try:
        if args.resume:
            result = runner.resume_run(args.resume, progress=not args.quiet)
        else:
            result = runner.run_loaded_scene(scene, pathlib.Path(args.scene).resolve().parent, out=args.out,
                                             arch=args.arch, progress=not args.quiet,
                                             overwrite=args.overwrite)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_SCENE_ERROR
    except (runner.RunSetupError, FolderInUse) as exc:
        print(f"breakdem run: {exc}", file=sys.stderr)
        return EXIT_SCENE_ERROR
    except runner.RunFailed as exc:
        print(f"breakdem run: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED
    if result.already_complete:
        print(f"{result.directory}: the run is complete ({result.stop_reason}, t = {result.time:.6g} s, "
              f"{result.steps} steps); nothing to resume, nothing changed")
        return 0
    if result.interrupted:
        print(f"interrupted at t = {result.time:.6g} s; output so far in {result.directory} "
              f"(continue with: breakdem run --resume {result.directory})", file=sys.stderr)
        return EXIT_SIGNAL_BASE + (result.stop_signal or signal.SIGINT)
    print(f"done: {result.steps} steps, t = {result.time:.6g} s ({result.stop_reason}); "
          f"ParaView series: {result.directory / 'particles.pvd'}")
    return 0
