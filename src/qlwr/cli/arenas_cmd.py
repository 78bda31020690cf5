"""``qlwr arenas``: list the shipped arenas, describe one, draw it to PNG."""

from __future__ import annotations

import argparse

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("arenas", help="list the shipped arenas or draw one to PNG")
    p.add_argument("arena", nargs="?", help="arena name or path to describe (default: list all)")
    p.add_argument(
        "--png", type=output_arg, help="write a picture of the arena (with a robot) here"
    )
    p.add_argument("--rays", action="store_true", help="draw a robot and its IR rays")
    p.add_argument("--seed", type=int, default=0, help="seed of the robot's random pose")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr._files import check_png
    from qlwr.sim.arena import list_arenas, load_arena

    if args.png is not None:
        if args.arena is None:
            raise ValueError("--png: give an arena name to draw it")
        check_png(args.png, option="--png")
    if args.arena is None:
        for name in list_arenas():
            a = load_arena(name)
            first = a.description.strip().splitlines()[0] if a.description.strip() else ""
            print(f"{name:10s} {a.n_segments:3d} segments  {len(a.obstacles)} obstacles  {first}")
        return 0
    arena = load_arena(args.arena)
    angles = arena.corner_angles()
    print(f"{arena.name}: {arena.source}")
    print(
        f"  {arena.n_segments} segments, {len(arena.obstacles)} obstacles, "
        f"rotated {arena.rotate_deg} deg"
    )
    print(f"  free area for the robot: {arena.free_area(0.085):.2f} m^2")
    if len(angles):
        print(
            f"  sharpest corners (deg): {', '.join(f'{a:.0f}' for a in sorted(angles[:, 2])[:5])}"
        )
    if args.png:
        from qlwr.presets import load_preset
        from qlwr.sim.draw import draw_png

        out = draw_png(load_preset().world(arena), args.png, rays=args.rays, seed=args.seed)
        print(f"  wrote {out}")
    return 0
