"""The configuration search: Optuna trials scored by the thesis' acceptance criterion.

The thesis left open the control period (and so the step length and turn angle),
the IR fans, the quantisation, the noise and the bump semantics, and tuned its
rewards by hand until "the desired behavior emerged" (4.1). A trial here sets
those from :func:`suggest_preset`, trains a short Q-table in arena1, and scores its
greedy table and LWR controllers with :func:`qlwr.study.acceptance.score`.

Physical plausibility is built into the search space, never traded off:

* a TJ Pro drives at most 10 cm/s, so a control period ``T`` moves it at most
  ``0.1 T`` metres; the search picks ``T`` (20 Hz to 2.5 Hz, rates a 2 MHz HC11
  reading four IR detectors can keep) and drives at top speed;
* a turn is a motion primitive of its own: turning in place by ``theta`` at top
  wheel speed on the 15 cm axle takes ``theta * axle / (2 v)`` (0.39 s for 30
  degrees), so the search picks the turn angle (3 to 45 degrees) independently of
  ``T``. (A first study that tied the turn to one control period, at most
  ``2 v T / axle``, found no acceptable configuration: docs/configuration.md.)
* the front IR fans must see straight ahead (no blind cone): a fan pointing at
  ``d`` degrees is at least ``2 d`` wide;
* every reward but the collision's is non-negative, as the thesis found works
  best (4.1); the forward reward stays +5 to fix the scale.

The study lives in an SQLite file (Optuna's RDB storage), so a search resumes after
a kill and several processes can share one study.
"""

from __future__ import annotations

import contextlib
import math
import os
import sqlite3
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from qlwr._workers import exit_with_parent
from qlwr.presets import Preset, load_preset
from qlwr.sim.sensors import IRSensor
from qlwr.study.acceptance import AcceptanceBudget, measure, score

STUDY_NAME = "qlwr-configuration"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_BASE_THRESHOLDS = (8.0, 30.0, 100.0)
TRIAL_BUDGET = AcceptanceBudget(recovery_steps=100_000, first_collision_runs=60, max_steps=10_000)
"""A trial's acceptance budget: a third of the full bar's recovery steps."""


class StudyFileError(ValueError):
    """A study file that is not an Optuna SQLite study (never silently replaced)."""


def suggest_preset(trial: Any, base: Preset) -> Preset:
    """The preset a trial proposes: ``base`` with the searched fields replaced."""
    period = trial.suggest_float("control_period_s", 0.05, 0.4, log=True)
    turn_deg = trial.suggest_float("turn_deg", 3.0, 45.0)
    motion_noise = trial.suggest_float("motion_noise", 0.0, 0.1)
    turn_noise_deg = trial.suggest_float("turn_noise_deg", 0.0, 3.0)
    ir_noise = trial.suggest_float("ir_noise", 0.0, 4.0)
    front_dir = trial.suggest_float("front_direction_deg", 8.0, 30.0)
    front_extra = trial.suggest_float("front_overlap_deg", 0.0, 20.0)
    gamma = trial.suggest_float("gamma", 0.6, 0.95)
    turn_r = trial.suggest_float("reward_turn", 0.0, 3.0)
    backup_r = trial.suggest_float("reward_backup", 0.0, 2.0)
    collision_r = trial.suggest_float("reward_collision", -100.0, -5.0)
    thr_scale = trial.suggest_float("threshold_scale", 0.5, 2.0, log=True)
    bump = trial.suggest_categorical("bump", ["any", "each"])

    r = base.robot
    robot = replace(
        r,
        control_period_s=period,
        forward_m=None,
        backup_m=None,
        turn_rad=math.radians(turn_deg),
        motion_noise=motion_noise,
        turn_noise_rad=math.radians(turn_noise_deg),
    )
    fov = 2.0 * front_dir + front_extra
    ir = []
    for s in base.sensors.ir:
        if s.name.startswith("front"):
            sign = 1.0 if s.direction_deg >= 0 else -1.0
            s = IRSensor(s.name, s.mount_deg, sign * front_dir, fov, s.n_rays)
        ir.append(s)
    sensors = replace(base.sensors, ir=tuple(ir), ir_noise=ir_noise)
    rewards = {"forward": 5.0, "turn": turn_r, "backup": backup_r, "collision": collision_r}
    qlearning = replace(base.qlearning, gamma=gamma, rewards=rewards)
    thresholds = tuple(round(t * thr_scale, 1) for t in _BASE_THRESHOLDS)
    quantizer = replace(base.quantizer, thresholds=thresholds, bump=bump)
    return Preset(
        f"trial-{trial.number}",
        f"trial {trial.number} of {STUDY_NAME}",
        robot,
        sensors,
        qlearning,
        quantizer,
        "optuna",
    )


_OPTUNA_TABLES = frozenset({"studies", "trials", "version_info"})
"""Tables every Optuna RDB storage has: what makes an SQLite file a study."""


def check_base(base: Preset, train_steps: int) -> None:
    """Refuse a base preset on which some trial of the search space would fail.

    The trial presets at both corners of the space (every searched number at its
    lowest, then at its highest value) are built and checked, before any work.

    Parameters
    ----------
    base
        The preset the unsearched settings come from.
    train_steps
        Updates per trial.

    Raises
    ------
    ValueError
        If a corner gives an invalid configuration; the message names the preset
        and the field.
    """
    import optuna

    from qlwr.learn.trainer import TrainConfig

    # A trial of an in-memory study records the search space as suggest_preset asks.
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # no "new study created" line
    try:
        trial = optuna.create_study(storage=optuna.storages.InMemoryStorage()).ask()
    finally:
        optuna.logging.set_verbosity(verbosity)
    # Every value is suggested before the preset is built: a preset that fails with
    # these random values has still recorded the whole space.
    with contextlib.suppress(ValueError):
        suggest_preset(trial, base)
    for corner in ("lowest", "highest"):
        params: dict[str, Any] = {}
        for name, dist in trial.distributions.items():
            if isinstance(dist, optuna.distributions.CategoricalDistribution):
                params[name] = dist.choices[0 if corner == "lowest" else -1]
            else:
                params[name] = dist.low if corner == "lowest" else dist.high
        try:
            preset = suggest_preset(optuna.trial.FixedTrial(params), base)
            TrainConfig.from_preset(preset, steps=train_steps).world()
        except ValueError as exc:
            raise ValueError(
                f"--base {base.name}: the trials with the {corner} searched values would "
                f"fail: {exc}"
            ) from None


def check_study_file(path: os.PathLike[str] | str) -> Path:
    """Refuse a study path that exists but is not a readable Optuna study.

    Parameters
    ----------
    path
        The study file: an Optuna study (identified by its tables), an empty SQLite
        database, an empty file or a new path.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    StudyFileError
        If ``path`` is a folder, not an SQLite database, damaged, or a database of
        other tables (a results store, say); the file is only read.
    """
    p = Path(path)
    if p.is_dir():
        raise StudyFileError(f"study file {p}: is a folder; expected an SQLite file")
    if p.exists():
        with p.open("rb") as fh:
            head = fh.read(16)
        if p.stat().st_size and head != _SQLITE_MAGIC:
            raise StudyFileError(
                f"study file {p}: not an SQLite database (damaged or another file); "
                "expected an Optuna study written by `qlwr tune`; it was left untouched"
            )
        try:
            # Without a -wal file the database file is whole: read it as immutable, so
            # that looking at a WAL database leaves no -shm or -wal file behind.
            wal = p.with_name(p.name + "-wal").exists()
            uri = f"{p.resolve().as_uri()}?mode=ro" + ("" if wal else "&immutable=1")
            conn = sqlite3.connect(uri, uri=True)
            try:
                conn.execute("PRAGMA quick_check").fetchone()
                tables = {
                    row[0]
                    for row in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
                }
            finally:
                conn.close()
        except sqlite3.DatabaseError as exc:
            raise StudyFileError(f"study file {p}: damaged SQLite database ({exc})") from None
        if tables and not _OPTUNA_TABLES <= tables:
            shown = ", ".join(sorted(tables)[:6]) + (", ..." if len(tables) > 6 else "")
            raise StudyFileError(
                f"study file {p}: an SQLite database of other tables ({shown}), not an "
                "Optuna study; expected a study written by `qlwr tune` or a new file; it "
                "was opened read-only and left as it is"
            )
    return p


def open_study(path: os.PathLike[str] | str, seed: int = 0):
    """Create or reopen the study in ``path`` (TPE sampler, maximising the score)."""
    import optuna

    p = check_study_file(path)
    # Two processes creating one new study race to create its tables: the loser finds
    # them made and opens the study on a second try.
    for attempt in range(_OPEN_ATTEMPTS):
        try:
            return optuna.create_study(
                study_name=STUDY_NAME,
                storage=f"sqlite:///{p.resolve()}",
                direction="maximize",
                sampler=optuna.samplers.TPESampler(seed=seed, multivariate=True),
                load_if_exists=True,
            )
        except Exception as exc:  # Optuna wraps SQLAlchemy errors in several types
            if attempt + 1 < _OPEN_ATTEMPTS:
                time.sleep(0.2 * (attempt + 1))
                continue
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise StudyFileError(
                f"study file {p}: cannot be opened as an Optuna study ({first})"
            ) from None
    raise AssertionError("unreachable")  # pragma: no cover


_OPEN_ATTEMPTS = 4


def run_trial(
    preset: Preset, train_steps: int, seed: int = 0, budget: AcceptanceBudget | None = None
) -> dict[str, Any]:
    """Train ``preset`` in arena1 for ``train_steps`` and measure acceptance there."""
    from qlwr.learn.trainer import TrainConfig, Trainer

    every = 50_000
    cfg = TrainConfig.from_preset(
        preset,
        arena="arena1",
        steps=train_steps,
        seed=seed,
        history_every=every,
        checkpoint_every=every * max(1, train_steps // every),
    )
    start = time.perf_counter()
    run = Trainer(cfg).run()
    train_s = time.perf_counter() - start
    acc = measure(run, cfg.world(), budget or TRIAL_BUDGET)
    return {
        "score": score(acc.table, acc.lwr),
        "accepted": acc.accepted,
        "train_s": train_s,
        "eval_s": time.perf_counter() - start - train_s,
        **{f"table_{k}": v for k, v in acc.table.items()},
        **{f"lwr_{k}": v for k, v in acc.lwr.items()},
        "forward_step_m": preset.robot.forward_step_m,
        "turn_deg": math.degrees(preset.robot.turn_step_rad),
    }


def objective(
    base: Preset, train_steps: int, seed: int = 0, budget: AcceptanceBudget | None = None
):
    """The Optuna objective: the trial's score, every measure kept as a user attribute."""

    def _objective(trial: Any) -> float:
        out = run_trial(suggest_preset(trial, base), train_steps, seed, budget)
        for key, value in out.items():
            trial.set_user_attr(key, value)
        return out["score"]

    return _objective


def worker(path: str, job: dict[str, Any], n_trials: int, seed: int, parent: int) -> None:
    """One search process: ``n_trials`` trials on the shared study.

    ``job`` holds ``base`` (a preset record), ``train_steps`` and ``budget``.
    """
    import optuna

    from qlwr.presets import preset_from_record

    exit_with_parent(parent)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(path, seed=seed)
    budget = AcceptanceBudget(**job["budget"])
    fn = objective(preset_from_record(job["base"]), int(job["train_steps"]), budget=budget)
    study.optimize(fn, n_trials=n_trials)


def tune(
    path: os.PathLike[str] | str,
    n_trials: int,
    train_steps: int = 10_000_000,
    workers: int = 1,
    base: str | Preset | None = "thesis-literal",
    progress: Any = print,
    budget: AcceptanceBudget = TRIAL_BUDGET,
) -> Any:
    """Run ``n_trials`` more trials, split over ``workers`` processes.

    Parameters
    ----------
    path
        The study's SQLite file (created if missing, refused if damaged).
    n_trials
        Trials to add.
    train_steps
        Q-learning updates per trial.
    workers
        Processes sharing the study; each stops within a second of this one's death.
    base
        Preset of the settings the search leaves alone.
    progress
        Called with a status line (trials, rate, best score, ETA) when a trial ends.
    budget
        Acceptance budget of a trial.

    Returns
    -------
    optuna.Study
    """
    import dataclasses
    import multiprocessing as mp

    preset = load_preset(base)
    check_base(preset, train_steps)
    study = open_study(path)  # validates the file before any work starts
    done0 = len(study.trials)
    job = {
        "base": preset.to_dict(),
        "train_steps": train_steps,
        "budget": dataclasses.asdict(budget),
    }
    ctx = mp.get_context("spawn")
    share = [n_trials // workers + (i < n_trials % workers) for i in range(workers)]
    procs = [
        ctx.Process(target=worker, args=(str(path), job, k, i + done0, os.getpid()), daemon=True)
        for i, k in enumerate(share)
        if k
    ]
    start = time.perf_counter()
    for p in procs:
        p.start()
    shown = 0
    try:
        while any(p.is_alive() for p in procs):
            time.sleep(2.0)
            finished = [t for t in study.get_trials(deepcopy=False) if t.state.is_finished()]
            n_new = len(finished) - done0
            elapsed = time.perf_counter() - start
            if progress and n_new > shown:
                shown = n_new
                eta = elapsed / n_new * max(0, n_trials - n_new)
                best = max((t.value for t in finished if t.value is not None), default=math.nan)
                progress(
                    f"trials {n_new}/{n_trials}  {n_new / elapsed * 60:.1f}/min  "
                    f"best score {best:.3f}  ETA {eta / 60:.1f} min"
                )
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join()
    failed = [p.exitcode for p in procs if p.exitcode]
    if failed:
        raise RuntimeError(f"{len(failed)} search worker(s) failed (exit codes {failed})")
    return study


def best_preset(study: Any, base: str | Preset | None = "thesis-literal") -> Preset:
    """The preset of the study's best trial."""
    import optuna

    fixed = optuna.trial.FixedTrial(study.best_trial.params, study.best_trial.number)
    return suggest_preset(fixed, load_preset(base))


__all__ = ["STUDY_NAME", "StudyFileError", "best_preset", "open_study", "run_trial", "tune"]
