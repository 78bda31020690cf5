"""``qlwr bench``: measure the hot paths' speed on this machine."""

from __future__ import annotations

import argparse
import json
import os
import platform

TARGETS = {
    "kernel_steps_per_s": 2_000_000,
    "env_steps_per_s": 50_000,
    "vector_env_steps_per_s": 1_000_000,
    "batched_steps_per_s": 2_000_000,
    "train_updates_per_s": 1_300_000,
    "lwr_controller_steps_per_s": 1_000_000,
    "table_controller_steps_per_s": 1_000_000,
    "thesis_cell_s": 3_600,
}


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("bench", help="measure steps/s of the simulator, trainer and controllers")
    p.add_argument("--arena", default="arena1", help="arena name or path (default: arena1)")
    p.add_argument(
        "--preset",
        default=None,
        metavar="NAME|PATH",
        help="robot and sensors (default: 'default'; 'thesis-literal' for the thesis')",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these benchmarks")
    p.add_argument("--scale", type=float, default=1.0, help="fraction of the default work")
    p.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="interleaved runs of every benchmark; each key is the best (default: 3)",
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--profile",
        action="store_true",
        help="split a training step and an LWR-controller step into their parts, in ns",
    )
    what.add_argument(
        "--hashes",
        action="store_true",
        help="print hashes of short fixed runs, to compare two checkouts' results",
    )
    p.add_argument(
        "--thorough",
        action="store_true",
        help="with --hashes: also every tabular method, resumed runs, controllers built "
        "two ways and committed runs (minutes; the check of a refactoring)",
    )
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.cli import check_lowest

    if not args.scale > 0 or args.scale > 100:
        raise ValueError(f"--scale: expected a number in (0, 100], got {args.scale}")
    check_lowest(args, {"repeats": 1})
    if args.thorough and not args.hashes:
        raise ValueError("--thorough goes with --hashes")
    if args.hashes:
        return _hashes(args)
    if args.profile:
        return _profile(args)
    from qlwr.bench import REFERENCE_SUFFIX, SPREAD_SUFFIX, run_benchmarks

    results = run_benchmarks(args.arena, args.only, args.scale, args.preset, args.repeats)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    preset = args.preset or "default"
    print(
        f"qlwr bench on {args.arena}, preset {preset}: "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"best of {args.repeats} interleaved runs"
    )
    for key, value in results.items():
        if key.endswith(SPREAD_SUFFIX):
            continue
        spread = results.get(key + SPREAD_SUFFIX)
        spread_text = "" if spread is None else f"  (spread {100 * spread:.0f}%)"
        if key.endswith(REFERENCE_SUFFIX):
            base = key.removesuffix(REFERENCE_SUFFIX)
            ratio = results[base] / value if value > 0 else float("nan")
            print(
                f"    {'without the scan cache':26s} {value:>14,.0f}  (cached: {ratio:.2f}x)"
                f"{spread_text}"
            )
            continue
        target = TARGETS.get(key)
        lower_is_better = key.endswith("_s") and not key.endswith("per_s")
        meets = target is not None and (value <= target if lower_is_better else value >= target)
        verdict = (
            "" if target is None else ("  meets" if meets else "  MISSES") + f" target {target:,}"
        )
        print(f"  {key:28s} {value:>14,.0f}{verdict}{spread_text}")
    return 0


def _hashes(args: argparse.Namespace) -> int:
    from qlwr.result_hashes import PRESETS, result_hashes, thorough_hashes

    presets = (args.preset,) if args.preset else PRESETS
    hashes = result_hashes(presets, args.arena)
    if args.thorough:
        hashes.update(thorough_hashes(presets))
    if args.json:
        print(json.dumps(hashes, indent=2))
    else:
        for key, value in hashes.items():
            print(f"{value}  {key}")
    return 0


def _profile(args: argparse.Namespace) -> int:
    from qlwr.presets import load_preset
    from qlwr.profile import profile_lwr, profile_training

    world = load_preset(args.preset).world(args.arena)
    n = max(10_000, int(300_000 * args.scale))
    profiles = [profile_training(world, n), profile_lwr(world, n)]
    if args.json:
        print(
            json.dumps(
                [
                    {"what": p.what, "step_ns": p.step_ns, "parts_ns": p.parts, "notes": p.notes}
                    for p in profiles
                ],
                indent=2,
            )
        )
        return 0
    print(f"qlwr bench --profile on {args.arena}, preset {args.preset or 'default'}:")
    for p in profiles:
        print(f"  {p.what}: {p.step_ns:,.0f} ns per step")
        for part, ns, share in p.rows():
            print(f"    {part:38s} {ns:>8,.0f} ns  {100 * share:5.1f}%")
        notes = ", ".join(f"{k} {v:,.3g}" for k, v in p.notes.items())
        print(f"    ({notes})")
    return 0
