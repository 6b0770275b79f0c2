"""``pals report BATCH``: the paper's numbers beside the batch's, and the ride figures.

Thin: calls :func:`pals_mj.report.build.build_report`, which writes
``BATCH/report/`` whole (report.md and PNG figures).
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("batch", help="a batch folder written by pals batch")
    p.add_argument("--out", default=None, help="report folder (default BATCH/report)")


def main(args: argparse.Namespace) -> int:
    from pals_mj.report.build import build_report

    try:
        out = build_report(args.batch, args.out)
    except FileNotFoundError as e:
        print(f"pals report: error: {e}", file=sys.stderr)
        return 2
    print(f"pals report: {out / 'report.md'}", file=sys.stderr)
    return 0
