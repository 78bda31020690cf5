"""Figures of the report that come from the trained runs rather than the store:
the IR rays (3-2), coverage (4-2), convergence (4-3) and boundary smoothing (5-10)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qlwr.experiments import figures
from qlwr.experiments.protocol import ProtocolConfig


def boundary_line(run, lwr, n_points: int = 241):
    """Q-values of the table and of LWR along a line in input space.

    The line varies the front-left IR reading from 0 to 2.5 times its top threshold
    with the other sensors at 0 and the switches released, so it crosses every
    level boundary of that sensor.
    """
    qz = run.quantizer
    thresholds = np.atleast_2d(np.asarray(qz.thresholds, dtype=float))[0]
    x = np.linspace(0.0, min(255.0, 2.5 * float(thresholds[-1])), n_points)
    obs = np.zeros((n_points, 8))
    obs[:, 0] = x
    states = np.asarray(qz.encode(obs))
    table_q = run.q[states]
    lwr_q = np.array([lwr.q_values(o) for o in obs])
    return x, table_q, lwr_q, thresholds


def write_run_figures(out: Path, cfg: ProtocolConfig, run_dirs: dict) -> dict[str, str]:
    """Draw the run-based figures into ``out/figures``; returns ``{title: file name}``."""
    from qlwr.control import LWRController
    from qlwr.control.evaluate import recovery_run
    from qlwr.learn.convergence import plot_convergence
    from qlwr.learn.run_folder import load_run
    from qlwr.sim.arena import load_arena
    from qlwr.sim.draw import draw_png

    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    main = cfg.arenas[0]
    arena = load_arena(main)
    run = load_run(run_dirs[(main, cfg.seeds[0])])
    made: dict[str, str] = {}
    draw_png(run.config.world(), fig_dir / "ir_rays.png", rays=True, seed=3)
    made["the IR rays: 9-ray front fans, 3-ray side fans (Fig. 3-2)"] = "ir_rays.png"
    plot_convergence(
        run.history,
        run.quantizer.n_states,
        fig_dir / "convergence.png",
        title=f"Q-table convergence, {main}, seed {cfg.seeds[0]}",
    )
    made["Q-sum convergence with the Kearns-Singh estimate (Fig. 4-3)"] = "convergence.png"
    figures.fig_coverage(
        arena,
        run.coverage,
        run.coverage_extent,
        fig_dir / "coverage_training.png",
        f"coverage while learning ({run.config.steps:,} steps)",
    )
    made["coverage during Q-learning (10% exploration)"] = "coverage_training.png"

    lwr = LWRController.from_run(run, power=2.0, degree=0)
    world = run.config.world()  # the run's own robot and sensors
    pose = arena.sample_free_poses(np.random.default_rng(cfg.base_seed), 1, world.robot.radius_m)[0]
    steps = 300_000
    res = recovery_run(world, lwr, tuple(pose), steps, seed=cfg.base_seed)
    figures.fig_coverage(
        arena,
        res.coverage,
        res.extent,
        fig_dir / "coverage_lwr.png",
        f"LWR n=2 controller, {steps:,} steps: {res.coverage_fraction:.0%} of "
        f"the reachable area, {res.collisions} collisions",
    )
    made["area covered by the LWR controller over 300,000 steps (Fig. 4-2)"] = "coverage_lwr.png"

    x, tq, lq, thr = boundary_line(run, lwr)
    figures.fig_boundary(
        x,
        tq[:, [0, 2]],
        lq[:, [0, 2]],
        ["forward", "turn right"],
        thr,
        fig_dir / "boundary_smoothing.png",
        "front-left IR reading (others 0, no bump)",
    )
    made["boundary smoothing along a line crossing state boundaries (Fig. 5-10)"] = (
        "boundary_smoothing.png"
    )
    return made
