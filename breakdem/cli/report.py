"""``breakdem report DIR``: PNG plots and a ``report.md`` index of a run folder (see :mod:`breakdem.output.report`).

Imports no Taichi.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breakdem report`` (called by :mod:`breakdem.cli`)."""
    parser.add_argument("directory", metavar="DIR", help="a run folder written by `breakdem run`")
    parser.add_argument("--out", metavar="DIR", help="where the plots and report.md go (default DIR/report)")
    parser.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``breakdem report``; returns the exit code."""
    from breakdem.output.campaign_report import is_campaign, make_campaign_report
    from breakdem.output.report import make_report

    try:
        if is_campaign(args.directory):        # a campaign folder: its checks against the model
            report = make_campaign_report(args.directory, args.out)
        else:
            report = make_report(args.directory, args.out)
    except FileNotFoundError as exc:
        print(f"breakdem report: error: {exc}", file=sys.stderr)
        return 2
    for path in report.plots.values():
        print(f"wrote {path}")
    for name, reason in report.skipped.items():
        print(f"skipped {name}: {reason}")
    for name, verdict in getattr(report, "verdicts", {}).items():
        print(f"{name}: {verdict}")
    print(f"index: {report.index}")
    return 0
