"""``qlwr train``: generate a Q-table at thesis scale, resumably, one or many seeds."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from qlwr._counts import parse_count
from qlwr.cli import output_arg
from qlwr.learn.methods import get_method, methods

if TYPE_CHECKING:
    from qlwr.learn.parallel import SeedsProgress

DEFAULT_ARENA = "arena1"
DEFAULT_STEPS = 650_000_000


def _thresholds(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers such as 8,30,100, got {text!r}"
        ) from None


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "train",
        help="tabular Q-learning at thesis scale (650M updates), resumable",
        description="Learn a Q-table over quantised sensor states in one long life "
        "(thesis 4.1-4.2). Writes qtable.npz, history.csv, run.json, coverage.npz, "
        "collisions.npz, convergence.png and checkpoint.npz into --out.",
    )
    p.add_argument(
        "--out", type=output_arg, required=True, help="run folder (parent folder with --seeds)"
    )
    p.add_argument("--arena", default=None, help=f"arena name or path (default {DEFAULT_ARENA})")
    p.add_argument(
        "--steps",
        type=parse_count,
        default=None,
        help=f"total Q-updates (default {DEFAULT_STEPS:_}); accepts 650_000_000, 650M",
    )
    p.add_argument(
        "--seed", type=int, default=None, help="seed (default 0); first seed with --seeds"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue from the run folder's checkpoint (without one, a fresh run only in "
        "an empty or new folder)",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="train N seeds (seed .. seed+N-1) in parallel, one folder each below --out",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="processes for --seeds (default: cores)"
    )
    p.add_argument(
        "--cluster",
        default=None,
        metavar="SPEC",
        help="with --seeds: 'local' (processes, default), 'local-cluster' (Dask on this "
        "machine) or a Dask scheduler tcp://HOST:PORT; each seed one task",
    )
    p.add_argument(
        "--checkpoint-every",
        type=parse_count,
        default=None,
        help="steps between checkpoints (default 10M; a multiple of --history-every)",
    )
    p.add_argument(
        "--history-every",
        type=parse_count,
        default=None,
        help="steps between history rows and Q-table saves (default 50_000)",
    )
    p.add_argument("--alpha", type=float, default=None, help="learning rate (default 0.4)")
    p.add_argument("--gamma", type=float, default=None, help="discount factor (default 0.7)")
    p.add_argument("--epsilon", type=float, default=None, help="random-action fraction (0.1)")
    p.add_argument("--q-init", type=float, default=None, help="initial Q-value (default 0)")
    p.add_argument(
        "--thresholds",
        type=_thresholds,
        default=None,
        help="IR level thresholds, comma-separated (default 8,30,100)",
    )
    p.add_argument(
        "--bump",
        choices=("any", "each"),
        default=None,
        help="one bump bit for any switch (default) or one per switch",
    )
    p.add_argument(
        "--coverage-cell",
        type=float,
        default=None,
        help="coverage grid cell in metres (default 0.05; 0 turns it off)",
    )
    p.add_argument(
        "--collision-cap",
        type=parse_count,
        default=None,
        help="latest collision positions kept (default 100_000)",
    )
    p.add_argument(
        "--sample-cap",
        type=parse_count,
        default=None,
        help="reservoir sample of observations for Lloyd iterations (default 0)",
    )
    p.add_argument(
        "--lloyd-iters",
        type=int,
        default=0,
        help="further Lloyd iterations after training (needs --sample-cap)",
    )
    p.add_argument(
        "--preset",
        default=None,
        metavar="NAME|PATH",
        help="robot, sensors, learner and quantiser (default: the 'default' preset; "
        "'thesis-literal' is the thesis' numbers; see docs/configuration.md)",
    )
    p.add_argument(
        "--method",
        default=None,
        metavar="NAME",
        help="learning method: "
        + ", ".join(f"{m.name} ({m.summary})" for m in methods())
        + "; see docs/extended.md",
    )
    for m in methods():
        if m.options:
            group = p.add_argument_group(f"--method {m.name}")
            for o in m.options:
                group.add_argument(
                    o.flag, dest=o.dest, type=o.type, choices=o.choices, default=None, help=o.help
                )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    return p


def _method_options(args: argparse.Namespace) -> dict:
    """The method options given on the command line, as fields of its configuration."""
    name = getattr(args, "method", None)
    if name is None:
        return {}
    spec = get_method(name)
    given = {o.field: getattr(args, o.dest, None) for o in spec.options}
    return {k: v for k, v in given.items() if v is not None}


def _apply_args(cfg, args: argparse.Namespace):
    """``cfg`` with every option the user gave on the command line."""
    from qlwr.learn.quantize import Quantizer

    top = {
        "arena": args.arena,
        "steps": args.steps,
        "seed": args.seed,
        "checkpoint_every": args.checkpoint_every,
        "history_every": args.history_every,
        "coverage_cell_m": args.coverage_cell,
        "collision_cap": args.collision_cap,
        "sample_cap": args.sample_cap,
    }
    learn = {
        "alpha": args.alpha,
        "gamma": args.gamma,
        "epsilon": args.epsilon,
        "q_init": args.q_init,
    }
    changes = {k: v for k, v in top.items() if v is not None}
    learn = {k: v for k, v in learn.items() if v is not None}
    if learn:
        changes["qlearning"] = dataclasses.replace(cfg.qlearning, **learn)
    if args.thresholds is not None or args.bump is not None:
        q = cfg.quantizer.to_dict()
        if args.thresholds is not None:
            q["thresholds"] = list(args.thresholds)
        if args.bump is not None:
            q["bump"] = args.bump
        changes["quantizer"] = Quantizer.from_dict(q)
    if args.method is not None:
        changes["method"] = args.method
    given = _method_options(args)
    if given:
        own = cfg.method_config if args.method in (None, cfg.method) else None
        spec = get_method(changes.get("method", cfg.method))
        changes["method_config"] = dataclasses.replace(own or spec.default_config(), **given)
    elif changes.get("method", cfg.method) != cfg.method:
        changes["method_config"] = None
    if "history_every" in changes and "checkpoint_every" not in changes:
        every = changes["history_every"]
        changes["checkpoint_every"] = max(every, cfg.checkpoint_every // every * every)
    return dataclasses.replace(cfg, **changes)


def _config_for(run_dir: Path, args: argparse.Namespace, seed: int | None = None):
    """The run's parameters: the checkpoint's when resuming, else the defaults,
    with the command line's options applied either way."""
    from qlwr.learn.trainer import saved_config

    base = saved_config(run_dir) if args.resume else None
    if base is not None and args.preset is not None:
        from qlwr.learn.trainer import TrainConfig

        # The preset as it reads now: open_run compares it with the run's by value.
        p = TrainConfig.from_preset(args.preset)
        parts = ("robot", "sensors", "qlearning", "quantizer", "preset")
        base = dataclasses.replace(base, **{k: getattr(p, k) for k in parts})
    cfg = _apply_args(base, args) if base is not None else _fresh_config(args)
    return cfg if seed is None else dataclasses.replace(cfg, seed=seed)


def _fresh_config(args: argparse.Namespace):
    """The parameters of a new run: the preset's, with the command line's options."""
    from qlwr.learn.trainer import TrainConfig

    return _apply_args(
        TrainConfig.from_preset(args.preset, arena=DEFAULT_ARENA, steps=DEFAULT_STEPS), args
    )


def _check_lloyd(cfg, args: argparse.Namespace) -> None:
    if args.lloyd_iters and cfg.sample_cap == 0:
        raise ValueError(
            "--lloyd-iters needs a sample of observations; add --sample-cap N (e.g. 1M)"
        )


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = round(seconds)
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else f"{m}m{s:02d}s"


def _rate(per_s: float) -> str:
    return f"{per_s / 1e6:.2f}M" if per_s >= 1e5 else f"{per_s:,.0f}"


class _ProgressLine:
    """A self-overwriting status line on stderr, at most a few times a second."""

    def __init__(self, enabled: bool, every_s: float = 0.5) -> None:
        self.enabled = enabled
        self.every_s = every_s
        self._last = 0.0
        self._width = 0

    def show(self, text: str, force: bool = False) -> None:
        now = time.monotonic()
        if not self.enabled or (not force and now - self._last < self.every_s):
            return
        self._last = now
        pad = max(0, self._width - len(text))
        self._width = len(text)
        sys.stderr.write("\r" + text + " " * pad)
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self._width:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _single(args: argparse.Namespace) -> int:
    import numpy as np

    from qlwr.learn.convergence import kearns_singh_transitions
    from qlwr.learn.trainer import open_run

    out: Path = args.out
    cfg = _config_for(out, args)
    _check_lloyd(cfg, args)
    trainer = open_run(cfg, out, args.resume)
    if args.resume and trainer.step:
        print(f"resuming {out} at step {trainer.step:,} of {cfg.steps:,}", flush=True)
    elif args.resume:
        print(f"{out}: no checkpoint yet, starting a fresh run", flush=True)
    if not args.quiet:
        print("compiling kernels (cached after the first run) ...", flush=True)
    line = _ProgressLine(not args.quiet)

    def progress(p) -> None:
        line.show(
            f"  {p.step:>13,}/{p.target:,} {100.0 * p.step / max(p.target, 1):5.1f}%  "
            f"{_rate(p.steps_per_s)} steps/s  ETA {_duration(p.eta_s)}  "
            f"collisions/window {p.window_collisions:,}",
            force=p.step >= p.target,
        )

    try:
        result = trainer.run(progress=progress)
    finally:
        line.close()
    h = result.history
    summary = result.info["summary"]
    timing = result.info["timings"]
    print(
        f"wrote {out}: {h.step[-1] if len(h) else trainer.step:,} steps, "
        f"{timing['seconds']:.1f} s timed ({_rate(timing['steps_per_s'] or 0)} steps/s), "
        f"{result.collisions_total:,} collisions, "
        f"{summary['states_visited']}/{summary['n_states']} states visited"
    )
    if len(h) >= 2:
        print(
            f"collisions per {cfg.history_every:,} steps: first window {h.collisions[0]:,}, "
            f"last {h.collisions[-1]:,}"
        )
    ks = kearns_singh_transitions(cfg.quantizer.n_states, log=np.log10)
    level = summary["levelling_off_step"]
    where = f"{level / 1e6:.1f}M steps" if level is not None else "? (history too short)"
    n = cfg.quantizer.n_states
    print(
        f"abs Q-sum levels off at {where}; Kearns-Singh (Eq. 2-23, log10, N={n}): {ks / 1e6:.1f}M"
    )
    if args.lloyd_iters:
        from qlwr.learn.lloyd import write_lloyd

        print(f"wrote {write_lloyd(out, args.lloyd_iters)}")
    return 0


def parallel_progress(summary: SeedsProgress) -> str:
    """The progress line of several seeds from a
    :class:`~qlwr.learn.parallel.SeedsProgress`."""
    running = summary.running
    parts = " ".join(f"s{s}:{100.0 * p.step / max(p.target, 1):.0f}%" for s, p in running.items())
    coll = ",".join(str(p.window_collisions) for p in running.values())
    return (
        f"  {parts}  {100.0 * summary.fraction:5.1f}%  {_rate(summary.steps_per_s)} steps/s  "
        f"ETA {_duration(summary.eta_s)}  collisions/window {coll}"
    )


def _parallel(args: argparse.Namespace) -> int:
    from qlwr.learn.parallel import SeedsAccount, train_many

    first = args.seed if args.seed is not None else 0
    arena = Path(args.arena or DEFAULT_ARENA).stem
    configs = []
    for seed in range(first, first + args.seeds):
        # Folder names follow TrainConfig.run_name of the command line's options.
        named = dataclasses.replace(_fresh_config(args), arena=arena, seed=seed)
        configs.append(_config_for(args.out / named.run_name, args, seed))
    _check_lloyd(configs[0], args)
    line = _ProgressLine(not args.quiet)
    t0 = time.perf_counter()
    account = SeedsAccount.of_runs(configs, args.out, args.resume, args.workers)

    def progress(latest) -> None:
        line.show(parallel_progress(account(latest)))

    if not args.quiet:
        where = (
            f"up to {args.workers or 'all'} cores"
            if args.cluster in (None, "local")
            else f"the Dask cluster {args.cluster}"
        )
        print(f"training {len(configs)} seeds on {where} below {args.out} ...", flush=True)
    try:
        rows = train_many(
            configs, args.out, args.resume, args.workers, progress, cluster=args.cluster
        )
    finally:
        line.close()
    for r in rows:
        print(
            f"seed {r['seed']}: {r['steps']:,} steps, {r['collisions']:,} collisions, "
            f"{r['seconds']:.1f} s -> {r['run_dir']}"
        )
    print(f"{len(rows)} seeds in {_duration(time.perf_counter() - t0)}")
    if args.lloyd_iters:
        from qlwr.learn.lloyd import write_lloyd

        for r in rows:
            print(f"wrote {write_lloyd(r['run_dir'], args.lloyd_iters)}")
    return 0


_LOWEST = {
    "steps": 1,
    "seed": 0,
    "seeds": 1,
    "workers": 1,
    "history_every": 1,
    "checkpoint_every": 1,
    "collision_cap": 0,
    "sample_cap": 0,
    "lloyd_iters": 0,
}


def _check_options(args: argparse.Namespace) -> None:
    """Every numeric option in range, named as typed, before anything runs; every
    method option given with its method and accepted by its configuration."""
    from qlwr.cli import check_lowest

    check_lowest(args, _LOWEST)
    known = methods()
    for m in known:
        check_lowest(args, {o.dest: o.lowest for o in m.options if o.lowest is not None})
    method = getattr(args, "method", None)
    names = [m.name for m in known]
    if method is not None and method not in names:
        raise ValueError(f"--method: unknown method {method!r}; expected one of {', '.join(names)}")
    for m in known:
        flags = [o.flag for o in m.options]
        if m.name != method and any(getattr(args, o.dest, None) is not None for o in m.options):
            verb = "applies" if len(flags) == 1 else "apply"
            raise ValueError(f"{', '.join(flags)}: only {verb} with --method {m.name}")
    given = _method_options(args)
    if given:
        spec = get_method(method)
        try:
            spec.config_type(**given)
        except ValueError as exc:
            field, _, rest = str(exc).partition(":")
            flag = next((o.flag for o in spec.options if field in (o.field, o.dest)), None)
            raise ValueError(f"{flag or '--' + field.replace('_', '-')}:{rest}") from None
    cell = getattr(args, "coverage_cell", None)
    if cell is not None and not (math.isfinite(cell) and cell >= 0):
        raise ValueError(f"--coverage-cell: expected metres >= 0 (0 turns it off), got {cell}")
    cluster = getattr(args, "cluster", None)
    if cluster is not None:
        from qlwr.sweeps.cluster import check_cluster, parse_spec

        if getattr(args, "seeds", None) is None:
            raise ValueError("--cluster: only applies with --seeds")
        if parse_spec(cluster) == "remote":
            check_cluster(cluster)


def run(args: argparse.Namespace) -> int:
    from qlwr.sim.arena import load_arena

    _check_options(args)
    if args.arena is not None:
        load_arena(args.arena)  # a bad arena is named here, not by a worker later
    if args.method is not None and get_method(args.method).train_command is not None:
        return get_method(args.method).train_command(args)
    if args.seeds is not None:
        return _parallel(args)
    return _single(args)
