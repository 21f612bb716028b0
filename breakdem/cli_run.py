"""``breakdem validate SCENE`` and ``breakdem run SCENE``.

Exit status: 0 done; 2 the scene (or a --set) has problems, listed on
stderr, nothing ran; 130 interrupted by Ctrl-C (the output so far is
complete and can be resumed with ``--resume DIR``).
"""

from __future__ import annotations

import argparse
import sys

EXIT_SCENE_ERROR = 2
EXIT_INTERRUPTED = 130


def add_validate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene file (TOML), see scenes/README.md")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override one value, e.g. --set stop.duration_s=1e-3 (repeatable)")
    parser.set_defaults(func=validate_command)


def validate_command(args) -> int:
    """Check a scene file (both its forms) and that its particles can be placed; run nothing."""
    from breakdem.scene import SceneError, load_scene, validate_file
    from breakdem.scene.placement import PlacementError, place_particles

    problems = validate_file(args.scene, args.overrides)
    if not problems:
        for small in (False, True):
            try:
                scene = load_scene(args.scene, args.overrides, small=small)
                placed = place_particles(scene)
            except SceneError as exc:       # a --set that does not fit the small form
                problems += exc.problems
                break
            except PlacementError as exc:
                form = " (in the [small] form)" if small else ""
                print(f"{args.scene}: particles: {exc}{form}", file=sys.stderr)
                return EXIT_SCENE_ERROR
            if not small:
                summary = (f"{args.scene}: OK: scene {scene.name!r}, {len(placed)} particles, "
                           f"{len(scene.geometry)} geometry bodies, {len(scene.materials)} materials")
    if problems:
        print(f"{len(problems)} problem{'s' if len(problems) != 1 else ''} in the scene file:",
              file=sys.stderr)
        for problem in problems:
            print(f"  {problem}", file=sys.stderr)
        return EXIT_SCENE_ERROR
    print(summary)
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
                        help="continue the interrupted run in DIR from its last checkpoint")
    from breakdem.cpu_wait import POLICIES  # (standard library only: no taichi import here)

    parser.add_argument("--cpu-wait", choices=POLICIES,
                        help="how idle cores wait between the step kernels on the cpu backend, overriding "
                             "BREAKDEM_CPU_WAIT (default passive; active: faster on virtual machines, "
                             "keeps the cores busy while stepping; see README, CPU threads)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.set_defaults(func=run_command)


def run_command(args) -> int:
    from breakdem.scene import SceneError

    try:
        from breakdem import runner
    except ImportError as exc:   # the DEM engine is not installed / not there yet
        print(f"breakdem run: the DEM engine is not available: {exc}", file=sys.stderr)
        return 1
    if not args.scene and not args.resume:
        print("breakdem run: give a scene file, or --resume DIR", file=sys.stderr)
        return EXIT_SCENE_ERROR
    from breakdem import cpu_wait
    try:
        cpu_wait.set_policy(args.cpu_wait)   # (None: BREAKDEM_CPU_WAIT's, checked here before anything runs)
        cpu_wait.policy()
    except ValueError as exc:
        print(f"breakdem run: {exc}", file=sys.stderr)
        return EXIT_SCENE_ERROR
    try:
        if args.resume:
            result = runner.resume_run(args.resume, progress=not args.quiet)
        else:
            result = runner.run_scene(args.scene, out=args.out, arch=args.arch,
                                      overrides=args.overrides, small=args.small,
                                      progress=not args.quiet)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_SCENE_ERROR
    except runner.RunSetupError as exc:
        print(f"breakdem run: {exc}", file=sys.stderr)
        return EXIT_SCENE_ERROR
    if result.interrupted:
        print(f"interrupted at t = {result.time:.6g} s; output so far in {result.directory} "
              f"(continue with: breakdem run --resume {result.directory})", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"done: {result.steps} steps, t = {result.time:.6g} s ({result.stop_reason}); "
          f"ParaView series: {result.directory / 'particles.pvd'}")
    return 0
