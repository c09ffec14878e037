"""`resmpc report render|check`: a REPORT.md from its summary.json, or the check that one still matches it."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from resmpc.runtime.studies.report_md import RENDERERS, check_report


def cmd_report(args) -> int:
    s = json.loads(Path(args.summary).read_text())
    render = RENDERERS[args.kind]
    if args.action == "render":
        sys.stdout.write(render(s))
        return 0
    probs = check_report(Path(args.report).read_text(), s, render)
    for p in probs:
        print(p)
    print(f"{args.report}: {'OK' if not probs else f'{len(probs)} problem(s)'}")
    return 1 if probs else 0


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="render a REPORT.md from its summary.json, or check that one matches it")
    p.add_argument("action", choices=("check", "render"))
    p.add_argument("--summary", required=True)
    p.add_argument("--report", default=None)
    p.add_argument("--kind", choices=tuple(RENDERERS), default="experiment")
    p.set_defaults(func=cmd_report)
