"""``fusionstereo analyze``: an analysis plugin on a CSV table of results."""
from __future__ import annotations

import json

from ..plugin.errors import InputError
from .common import key_values


def parse_ranges(text) -> dict:
    """``"a=80:90,b=1:2"`` -> ``{"a": (80.0, 90.0), "b": (1.0, 2.0)}``."""
    out = {}
    for part in filter(None, (text or "").split(",")):
        try:
            name, rng = part.split("=")
            lo, hi = rng.split(":")
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise InputError(f"--ranges {part!r}: expected NAME=LOW:HIGH") from None
    return out


def cmd_analyze(args) -> int:
    import pandas as pd  # deferred: pandas and the statistics stack load only for this command

    from ..stats.worksheet import analyze  # deferred, likewise
    result = analyze(args.table, args.analysis, [s.strip() for s in args.factors.split(",") if s.strip()],
                     [s.strip() for s in (args.response or "").split(",") if s.strip()],
                     parse_ranges(args.ranges), key_values(args.set, "--set"), args.out)
    payload = result.to_json()
    if args.json:
        print(json.dumps(payload, indent=2, default=str))
        return 0
    with pd.option_context("display.width", 160, "display.max_columns", 20, "display.precision", 5):
        for name, t in result.tables.items():
            print(f"\n== {name}\n{t.to_string()}")
    print("\n== summary\n" + json.dumps(payload["summary"], indent=2, default=str))
    for name, p in result.figures.items():
        print(f"figure {name}: {p}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("analyze", help="run an analysis (taguchi-sn, rsm, ...) on a CSV table")
    p.add_argument("table", help="CSV: factor columns in natural units, response columns")
    p.add_argument("--analysis", required=True, help="analysis plugin name")
    p.add_argument("--factors", required=True, help="factor columns, comma-separated")
    p.add_argument("--response", help="response column(s), comma-separated")
    p.add_argument("--ranges", help="coding ranges NAME=LOW:HIGH,... (coded -1 and +1)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="analysis parameter in TOML syntax (repeatable), e.g. model='\"linear\"'")
    p.add_argument("--out", help="folder for figures, tables/*.csv and NAME.json")
    p.add_argument("--json", action="store_true", help="print every table and figure path as JSON")
    p.set_defaults(func=cmd_analyze)
