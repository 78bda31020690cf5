"""``qlwr view``: the interactive viewer, or a headless run that saves a screenshot."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``view`` subcommand to ``sub``; return its parser."""
    from qlwr.viewer.controllers import CONTROLLER_NAMES

    p = sub.add_parser(
        "view",
        help="watch the robot in a window: pause, place it, slow down, show the IR rays",
        description="Open a window on the simulator (keys are shown on screen), or with "
        "--headless run a number of steps without a display and save the last frame.",
    )
    p.add_argument("--arena", default="arena1", help="arena name or path (default: arena1)")
    p.add_argument(
        "--controller",
        default="random",
        metavar="NAME|PATH",
        help=f"one of {', '.join(CONTROLLER_NAMES)} or a saved controller (default: random)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the start pose and controller")
    p.add_argument(
        "--speed",
        default="100",
        help="steps per second to start at, or 'max' (default: 100; real time is 20)",
    )
    p.add_argument(
        "--pose",
        type=float,
        nargs=3,
        metavar=("X_M", "Y_M", "THETA_DEG"),
        help="start pose (default: a random free pose)",
    )
    p.add_argument(
        "--preset",
        default=None,
        metavar="NAME|PATH",
        help="robot and sensors (default: 'default'; 'thesis-literal' is the thesis' numbers)",
    )
    p.add_argument("--size", type=int, default=600, help="arena view size in pixels")
    p.add_argument("--no-rays", action="store_true", help="start with the IR rays hidden")
    p.add_argument("--heat", action="store_true", help="start with the coverage heat shown")
    p.add_argument(
        "--out", type=output_arg, default=Path("."), help="folder for screenshots and recordings"
    )
    p.add_argument("--run", metavar="PATH", help="a trained run whose Q-values the panel shows")
    p.add_argument("--record", type=output_arg, help="record to this .gif or .mp4 file")
    p.add_argument("--headless", action="store_true", help="no window: run --steps and save")
    p.add_argument("--steps", type=int, help="steps of a --headless run (default: 1000)")
    p.add_argument(
        "--screenshot", type=output_arg, help="PNG of the last frame of a --headless run"
    )
    p.add_argument(
        "--frame-steps",
        type=int,
        help="steps between recorded frames of a --headless run (default: steps / 100)",
    )
    return p


def _parse_speed(text: str) -> float:
    if text.strip().lower() in ("max", "inf", "unlimited"):
        return math.inf
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise ValueError(f"--speed: expected steps per second > 0 or 'max', got {text!r}")
    return value


def _make_app(args: argparse.Namespace):
    from qlwr.viewer.app import ViewerApp
    from qlwr.viewer.controllers import load_qsource

    pose = None
    if args.pose is not None:
        x, y, deg = args.pose
        pose = (x, y, math.radians(deg))
    return ViewerApp(
        args.arena,
        args.controller,
        seed=args.seed,
        headless=args.headless,
        size_px=args.size,
        speed=_parse_speed(args.speed),
        out_dir=args.out,
        qsource=load_qsource(args.run) if args.run else None,
        pose=pose,
        show_rays=not args.no_rays,
        show_heat=args.heat,
        preset=args.preset,
    )


def _is_recording(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            head = fh.read(12)
    except OSError:
        return False
    return head[:6] in (b"GIF87a", b"GIF89a") or head[4:8] == b"ftyp"


def _check_record(path: Path) -> None:
    """Refuse a --record target that is an existing file other than a recording."""
    from qlwr._files import check_output

    check_output(path, option="--record", kind="a GIF or MP4 recording", is_kind=_is_recording)


def run(args: argparse.Namespace) -> int:
    """Run ``qlwr view``; return the exit code."""
    if not args.headless:
        for flag in ("steps", "screenshot", "frame_steps"):
            if getattr(args, flag) is not None:
                name = "--" + flag.replace("_", "-")
                raise ValueError(f"{name} applies to --headless runs only")
    if args.headless:
        return _run_headless(args)
    if args.record:
        _check_record(args.record)
    app = _make_app(args)
    if args.record:
        app.start_recording(args.record)
    app.run()
    return 0


def _run_headless(args: argparse.Namespace) -> int:
    from qlwr.viewer.recorder import Recorder

    steps = 1000 if args.steps is None else args.steps
    if steps < 0:
        raise ValueError(f"--steps: expected >= 0, got {steps}")
    frame_steps = args.frame_steps or max(1, steps // 100)
    if frame_steps < 1:
        raise ValueError(f"--frame-steps: expected >= 1, got {frame_steps}")
    if args.screenshot:
        from qlwr.viewer.capture import check_screenshot

        check_screenshot(args.screenshot)
    if args.record:
        _check_record(args.record)
    # Fail on a bad --record before spending time on the run.
    recorder = Recorder(args.record, fps=15) if args.record else None
    app = _make_app(args)
    try:
        if recorder is not None:
            recorder.add(app.render())
        done = 0
        start = time.perf_counter()
        while done < steps:
            n = app.advance(min(frame_steps, steps - done))
            done += n
            if recorder is not None:
                recorder.add(app.render())
            if n == 0 or app.paused:  # the controller failed
                raise ValueError(app.message)
        elapsed = time.perf_counter() - start
        rate = done / elapsed if elapsed > 0 else 0.0
        x, y, th = app.pose
        print(
            f"{app.sim.arena.name}, controller {app.controller_name}: {done:,} steps in "
            f"{elapsed:.2f} s ({rate:,.0f} steps/s), {app.collisions:,} collisions, "
            f"pose ({x:.3f}, {y:.3f}, {math.degrees(th):+.1f} deg)"
        )
        if args.screenshot:
            app.measured_rate = rate  # the panel's "measured" line: this run's rate
            print(f"wrote {app.screenshot(args.screenshot)}")
    finally:
        if recorder is not None:
            path = recorder.close()
            print(f"wrote {path} ({recorder.n_frames} frames)")
        app.close()
    return 0
