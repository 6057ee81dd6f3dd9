"""``fusionstereo match``, ``compare`` and ``conditions``: one pair, every method, the levels."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..plugin.errors import InputError
from .common import check_output, command, disparity_range, key_values, print_json, say_dataset
from .depth import add_depth_arguments, check_depth_options, pair_calibration, write_depth_outputs
from .sequence import cmd_match_sequence, wants_sequence

# The library is imported inside each command (with "# deferred" on the line): parsing, --help
# and argument errors then answer at once, before numba, OpenCV and pandas load.


def cmd_match(args) -> int:
    from ..matching.api import load_pair, make_matcher, match_report, matcher_label  # deferred
    from ..matching.cache import one_shot_cache  # deferred
    from ..matching.confidence import write_confidence  # deferred
    from ..matching.io import write_colour, write_disparity  # deferred
    if wants_sequence(args):
        return cmd_match_sequence(args)
    args.one_shot = True        # one pair: the process may end without its teardown (cli.main)
    for out, what in ((args.out, "--out"), (args.png, "--png"), (args.confidence, "--confidence")):
        check_output(out, what)
    check_confidence_option(args)
    check_depth_options(args)
    if args.seed is not None and args.seed < 0:
        raise InputError(f"--seed {args.seed}: a seed is a non-negative integer")
    overrides = key_values(args.set, "--set")
    matcher = make_matcher(args.matcher, args.config, overrides)
    pair = load_pair(args.dataset, args.pair, left=args.left, right=args.right,
                     disparities=disparity_range(args.disparities) if args.disparities else None,
                     gt=args.gt, gt_scale=args.gt_scale, condition=args.condition, seed=args.seed,
                     dataset_params=key_values(args.dataset_param, "--dataset-param"),
                     say=say_dataset(args))
    pair.validate()
    pair.calibration = pair_calibration(args, pair)
    if not args.quiet and (args.verbose or sys.stderr.isatty()):
        # a log gets only the results (or one error line); a terminal, what is running
        h, w = pair.left.shape[:2]
        print(f"matching {pair.name} ({w} x {h}, disparities {pair.disparities[0]}:"
              f"{pair.disparities[1]}) with {matcher_label(matcher)} ...", file=sys.stderr,
              flush=True)
    t = time.perf_counter()
    # a pipeline combines the confidence only for an output that uses it, and keeps no
    # stage in memory: nothing in this process would read it again
    options = {"cache": one_shot_cache()} if hasattr(matcher, "pipeline") else {}
    if hasattr(matcher, "pipeline") and not (args.confidence or args.ply):
        options["confidence"] = False
    result = matcher.match(pair, **options)
    report = match_report(pair, matcher, result, time.perf_counter() - t)
    if args.confidence and result.confidence is None:
        raise InputError(f"--confidence: matcher {matcher.name!r} gives no per-pixel confidence "
                         "(the fusion pipelines do)")
    wrote = write_depth_outputs(args, pair, result)
    if wrote:
        report["wrote"] = wrote
    if args.out:
        write_disparity(args.out, result.values)
        report["out"] = args.out
    if args.png:
        d0, d1 = pair.disparities
        write_colour(args.png, result.values, d0, d1, title=f"{pair.name}: {matcher_label(matcher)}")
        report["png"] = args.png
    if args.confidence:
        write_confidence(args.confidence, result.confidence)
        report["confidence"] = args.confidence
    if args.json:
        print_json(report, indent=2, default=str)
        return 0
    segs = f"  {report['segments']} segments" if "segments" in report else ""
    print(f"{pair.name}  {report['matcher']}  disparities {pair.disparities[0]}:"
          f"{pair.disparities[1]}  {report['seconds']:.2f} s  density {report['density']:.1f}%{segs}")
    if args.verbose and report.get("timings"):
        print("  stages:     " + ", ".join(f"{k} {v:.3f} s" for k, v in report["timings"].items()
                                           if k != "total"))
    if report.get("costs"):
        print("  costs:      " + ", ".join(
            name if label == name else f"{label} ({name})" for label, name in report["costs"].items()))
    if pair.gt is not None:
        keys = ("bad0.5", "bad1", "bad2", "bad4", "avgerr", "rms")
        print("  all known:  " + "  ".join(f"{k} {report[k]:.2f}" for k in keys))
        print("  non-occl.:  " + "  ".join(f"{k} {report['nonocc_' + k]:.2f}" for k in keys))
        official = [k.split(".", 2) for k in report if k.count(".") >= 2 and k[0].isalpha()]
        for bench, region in dict.fromkeys((b, r) for b, r, _ in official):
            print(f"  {bench} {region}: " + "  ".join(
                f"{m} {report[f'{b}.{r}.{m}']:.2f}" for b, r, m in official if (b, r) == (bench, region)))
    if "depth_mae" in report:
        print(f"  depth:      mae {report['depth_mae']:.4g} m  rmse {report['depth_rmse']:.4g} m"
              f"  rel {report['depth_rel']:.2f}%  over {report['depth_pixels']} pixels;  "
              + "  ".join(f"{k[6:]} {v:.2f}%" for k, v in report.items()
                          if k.startswith("depth_bad")))
    for key in ("out", "png", "confidence"):
        if key in report:
            print(f"  wrote {report[key]}")
    for path in report.get("wrote", []):
        print(f"  wrote {path}")
    return 0


def check_confidence_option(args) -> None:
    """Refuse a --confidence file that is neither .pfm nor .png, before any work."""
    if args.confidence is not None and Path(args.confidence).suffix.lower() not in (".pfm", ".png"):
        raise InputError(f"--confidence {args.confidence}: a .pfm or .png file expected")


def cmd_conditions(args) -> int:
    from ..matching.conditions import SETS, describe_conditions  # deferred
    info = describe_conditions()
    if args.json:
        print_json(info, indent=2, default=str)
        return 0
    for name, names in SETS.items():
        print(f"{name}: {', '.join(names)}")
    print("\nlevels (E I): the condition steps applied to a view")
    def text(steps):
        return "; ".join(f"{s['plugin']}(" + ", ".join(f"{a}={b}" for a, b in s.items() if a != "plugin")
                         + ")" for s in steps) or "identity"
    for k, steps in info["levels"].items():
        print(f"  {k}  {text(steps)}")
    print("\ndegradations (left view 11): the condition steps applied to the right view")
    for name, table in info["degradations"].items():
        print(f"  {name}  {text(table['right'])}")
    print("\nmodels: " + ", ".join(p["name"] for p in info["plugins"]))
    return 0


def cmd_compare(args) -> int:
    from ..matching.api import open_dataset  # deferred
    from ..matching.compare import benchmark_methods, default_methods, run_compare  # deferred
    from ..plugin.registry import get_registry  # deferred
    check_output(args.out, "--out", folder=True)
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: a seed is a non-negative integer")
    reg = get_registry()
    ds = open_dataset(args.dataset, key_values(args.dataset_param, "--dataset-param"), reg,
                      say_dataset(args))
    pairs = [p.strip() for p in args.pairs.split(",")] if args.pairs else ds.pairs()
    bench = getattr(ds, "benchmark", None)
    methods = ([m.strip() for m in args.methods.split(",")] if args.methods
               else benchmark_methods(reg) if bench else default_methods(reg))
    conditions = args.conditions or ("11-11" if bench or args.format else "paper-six")
    out = Path(args.out)
    df, md, figures = run_compare(ds, pairs, conditions, methods, out, reg, seed=args.seed,
                                  figure_method=args.figure_method, quiet=args.quiet,
                                  verbose=args.verbose, fmt=args.format)
    if args.json:
        print_json({"rows": json.loads(df.to_json(orient="records")),
                          "files": [str(out / "comparison.csv"), str(out / "comparison.md")],
                          "figures": {k: str(v) for k, v in figures.items()}}, indent=2)
        return 0
    print(md)
    print(f"wrote {out / 'comparison.csv'}, {out / 'comparison.md'}")
    for p in figures.values():
        print(f"figure {p}")
    return 0


EPILOG_MATCH = [
    'fusionstereo match --dataset motorcycle',
    'fusionstereo match LEFT.png RIGHT.png --disparities 0:63 --gt disp0.pfm --out d.pfm --png d.png',
    'fusionstereo match --dataset motorcycle --condition 11-20 --json',
    "fusionstereo match --dataset motorcycle --set 'costs.sad={}'        # add a cost",
    "fusionstereo match --dataset motorcycle --set 'costs={sad={}}'      # replace the costs",
    'fusionstereo match --dataset motorcycle --matcher opencv-sgbm',
    'fusionstereo match L.png R.png --disparities -20:-10',
    'fusionstereo match --dataset motorcycle --depth depth.pfm --ply cloud.ply',
    'fusionstereo match L.png R.png --disparities 0:63 --calibration calib.txt --ply cloud.ply',
    "fusionstereo match 'left/*.png' 'right/*.png' --disparities 0:63 --out disp/ --depth depth/",
    "fusionstereo match --dataset synthetic-sequence --pair 'frame-*' --json",
]

EPILOG_COMPARE = [
    'fusionstereo compare --dataset motorcycle --out results/compare',
    'fusionstereo compare --dataset ../shared/data/middlebury-2005 --conditions paper-six --methods opencv-sgbm,fusion --out results/m',
    'fusionstereo compare --dataset motorcycle --conditions 11-20 --out r --json',
    'fusionstereo compare --dataset middeval3 --dataset-param path=MiddEval3 --format middlebury --out r',
]

EPILOG_CONDITIONS = [
    'fusionstereo conditions',
    'fusionstereo conditions --json',
]


def add_parser(sub) -> None:
    sm = command(sub, "match", "match one stereo pair and score it",
        "Match one stereo pair (two image files, or a pair of a dataset) with the "
        "default pipeline, a --config file or another matcher, and score it against the ground "
        "truth when there is one: bad0.5 to bad4, average error, RMS, all known pixels and "
        "non-occluded ones, with the time of each stage.",
        EPILOG_MATCH)
    sm.add_argument("left", nargs="?", help="left (reference) image; a quoted glob or a video "
                    "for a sequence (then --out, --png, --depth, --ply name folders)")
    sm.add_argument("right", nargs="?", help="right image (a glob or a video for a sequence)")
    sm.add_argument("--disparities", help="search range MIN:MAX (pixels, inclusive)")
    sm.add_argument("--gt", help="ground truth of the left view (PFM or PNG)")
    sm.add_argument("--gt-scale", type=float, help="PNG ground truth value per pixel")
    sm.add_argument("--matcher", help="matcher plugin (default: fusion)")
    sm.add_argument("--config", help="TOML with a [pipeline] or a [matcher] table")
    sm.add_argument("--set", action="append", metavar="PATH=VALUE",
                    help="override a matcher or pipeline parameter by dotted path, the value "
                    "in TOML syntax (repeatable), e.g. --set 'costs={sad={}}' or "
                    "--set fuser.weight=0.3")
    sm.add_argument("--dataset", help="dataset plugin name, or a folder in a dataset's layout "
                    "(MiddEval3, KITTI 2012/2015, ETH3D, Middlebury scenes: detected)")
    sm.add_argument("--dataset-param", action="append", metavar="KEY=VALUE",
                    help="dataset parameter (repeatable), e.g. path=DIR")
    sm.add_argument("--pair", help="pair id within the dataset (default: the first); a glob "
                    "('frame-*') matches its pairs as a sequence")
    sm.add_argument("--condition", help="radiometric condition, e.g. 11-20 (left E I - right E I); "
                    "real images where the dataset has them, else the models")
    sm.add_argument("--seed", type=int, default=0, help="seed of the condition models' noise")
    sm.add_argument("--out", help="write the disparity map (.pfm, or .png as 16-bit)")
    sm.add_argument("--png", help="write a colourised PNG with a colour bar")
    sm.add_argument("--confidence", metavar="PATH", help="write the per-pixel confidence in "
                    "[0, 1] (.pfm float, or .png 16-bit: 65535 c; 0 where unknown)")
    sm.add_argument("--json", action="store_true", help="print one JSON object")
    add_depth_arguments(sm)
    sm.set_defaults(func=cmd_match)

    sp = command(sub, "compare", "every method on every pair and condition: table and figures",
        "Match every pair of a dataset under each condition with each method; write "
        "comparison.csv, comparison.md and figures (bad1 per condition, disparity maps), and "
        "print the table.",
        EPILOG_COMPARE)
    sp.add_argument("--dataset", required=True, help="dataset plugin name, or a folder in a "
                    "dataset's layout (MiddEval3, KITTI 2012/2015, ETH3D, Middlebury scenes: "
                    "detected)")
    sp.add_argument("--dataset-param", action="append", metavar="KEY=VALUE",
                    help="dataset parameter (repeatable), e.g. path=DIR")
    sp.add_argument("--pairs", help="pair ids, comma-separated (default: all)")
    sp.add_argument("--conditions", help="condition set or name (default paper-six; 11-11, the "
                    "pairs as given, for a benchmark's dataset or with --format)")
    sp.add_argument("--format", choices=("middlebury", "kitti", "eth3d"),
                    help="also write each method's results for that benchmark's upload, "
                    "under OUT/submission/METHOD/")
    sp.add_argument("--methods", help="comma-separated: matcher names, fusion:PRESET or pipeline .toml "
                    "files (default: BM, SGBM, each single cost, the paper's mix and fuzzy sets, fusion)")
    sp.add_argument("--figure-method", help="method whose disparity maps the views figure shows "
                    "(default: the last)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the condition models' noise")
    sp.add_argument("--out", required=True, help="folder for comparison.csv/.md and the figures")
    sp.add_argument("--quiet", action="store_true", help="no progress")
    sp.add_argument("--json", action="store_true", help="print the table and the files as JSON")
    sp.set_defaults(func=cmd_compare)

    sc = command(sub, "conditions", "list the condition sets and levels",
        "The named radiometric conditions (LE LI-RE RI: each view's exposure and "
        "illumination level), the sets (paper-six, grid-nine) and the parameters of each level.",
        EPILOG_CONDITIONS)
    sc.add_argument("--json", action="store_true", help="print them as JSON")
    sc.set_defaults(func=cmd_conditions)
