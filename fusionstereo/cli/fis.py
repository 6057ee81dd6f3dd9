"""``fusionstereo fis``: show, evaluate, draw and convert fuzzy rule bases."""
from __future__ import annotations

import json
from pathlib import Path

from ..plugin.errors import InputError


def _system(name):
    from .. import fuzzy  # deferred: the fuzzy engine compiles numba kernels on first use
    return fuzzy.load(name)


def cmd_show(args) -> int:
    s = _system(args.rulebase)
    if args.json:
        print(json.dumps(s.describe(), indent=2))
        return 0
    print(f"{s.name}: {s.kind}, and={s.and_method}, or={s.or_method}, implication="
          f"{s.imp_method}, aggregation={s.agg_method}, defuzzifier={s.defuzz}, "
          f"no rule firing -> {s.no_fire}")
    for role, variables in (("input", s.inputs), ("output", s.outputs)):
        for v in variables:
            print(f"\n{role} {v.name}  range [{v.range[0]:g}, {v.range[1]:g}]")
            for k, t in enumerate(v.terms, 1):
                print(f"  {k:>2}  {t.name:<16} {t.kind:<9} [{' '.join(f'{p:g}' for p in t.params)}]")
    print(f"\nrules ({len(s.rules)}):")
    for k, r in enumerate(s.rules, 1):
        print(f"  {k:>3}  {s.rule_text(r)}")
    table = s.rule_table()
    if table is not None:
        a, b, cells = table
        w = max(len(t.name) for t in s.outputs[0].terms + b.terms) + 1
        corner = f"{a.name} \\ {b.name}"
        print(f"\n{corner:<{w + 2}}" + "".join(f"{t.name:<{w}}" for t in b.terms))
        for ta, row in zip(a.terms, cells):
            print(f"{ta.name:<{w + 2}}" + "".join(f"{c:<{w}}" for c in row))
    return 0


def cmd_eval(args) -> int:
    from ..fuzzy.tables import read_inputs, write_outputs  # deferred, as _system
    s = _system(args.rulebase)
    x = read_inputs(args.input, len(s.inputs))
    write_outputs(args.output, s, s.evaluate(*x.T, exact=args.exact))
    note = "exact" if args.exact else f"compiled, max error {s.compile().max_error:.2e}"
    print(f"{len(x)} rows -> {args.output} ({note})")
    return 0


def cmd_surface(args) -> int:
    from ..fuzzy.plots import surface_figure  # deferred: matplotlib
    s = _system(args.rulebase)
    surface_figure(s, args.png)
    print(f"wrote {args.png}")
    return 0


def cmd_convert(args) -> int:
    from .. import fuzzy  # deferred, as _system
    s = _system(args.src)
    if Path(args.dst).suffix.lower() not in (".fis", ".toml"):
        raise InputError(f"{args.dst}: the output must end in .fis or .toml")
    fuzzy.write(s, args.dst)
    print(f"{args.src} -> {args.dst}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("fis", help="show, evaluate, draw and convert fuzzy rule bases")
    fs = p.add_subparsers(dest="fis_command", required=True)
    rb = "rule-base plugin name or .fis/.toml path"
    a = fs.add_parser("show", help="variables, terms and rules")
    a.add_argument("rulebase", help=rb)
    a.add_argument("--json", action="store_true")
    a.set_defaults(func=cmd_show)
    a = fs.add_parser("eval", help="evaluate a CSV of inputs (one column per input)")
    a.add_argument("rulebase", help=rb)
    a.add_argument("--input", required=True, help="CSV, one column per input, in order")
    a.add_argument("--output", required=True, help="CSV written, one column per output")
    a.add_argument("--exact", action="store_true", help="exact path instead of the lookup table")
    a.set_defaults(func=cmd_eval)
    a = fs.add_parser("surface", help="control surface and membership functions (PNG)")
    a.add_argument("rulebase", help=rb)
    a.add_argument("--png", required=True)
    a.set_defaults(func=cmd_surface)
    a = fs.add_parser("convert", help="convert between .fis and .toml")
    a.add_argument("src", help=rb)
    a.add_argument("dst", help="output path (.fis or .toml)")
    a.set_defaults(func=cmd_convert)
