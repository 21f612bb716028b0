"""The ``breakdem`` command line.

Each subcommand lives in its own module and registers itself here through
``SUBCOMMANDS``: a name mapped to ``"module:function"``, where the function
takes an ``argparse`` sub-parser and adds its arguments, and sets
``func=handler`` with ``parser.set_defaults``.  Modules are imported lazily
so that ``breakdem model`` never imports Taichi.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# name -> (module:add_arguments function, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "model": ("breakdem.cli.model:add_arguments",
              "tabulate the breakage model (probability, t10, Eq. 23 product) for a material"),
    "run": ("breakdem.cli.run:add_run_arguments",
            "run a scene file headless, writing VTK/.pvd, CSV tables and run.json"),
    "validate": ("breakdem.cli.run:add_validate_arguments",
                 "check a scene file without running it"),
    "report": ("breakdem.cli.report:add_arguments",
               "plot a run folder (size distribution, t10, proportion broken, striker) against the model"),
}


def build_parser() -> argparse.ArgumentParser:
    from breakdem import __version__

    parser = argparse.ArgumentParser(
        prog="breakdem",
        description="DEM particle-breakage simulator with the Tavares (UFRJ) breakage model.")
    parser.add_argument("--version", action="version", version=f"breakdem {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (target, help_text) in SUBCOMMANDS.items():
        module_name, func_name = target.split(":")
        add_arguments = getattr(importlib.import_module(module_name), func_name)
        add_arguments(sub.add_parser(name, help=help_text, description=help_text))
    return parser


EXIT_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    # stdout is for results: no Taichi banner when a subcommand imports it (run.json records the versions)
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        # Ctrl-C before a run's own handler was installed (imports, scene loading), or a
        # second Ctrl-C that aborts a run: a run folder keeps its last checkpoint
        print("breakdem: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
