"""``qlwr evaluate``: run an evaluation sweep from a TOML experiment file or flags."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qlwr.cli import output_arg

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(","))


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split(","))


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "evaluate",
        help="run an evaluation sweep (TOML experiment file or flags) into a results store",
    )
    p.add_argument("experiment", nargs="?", type=Path, help="TOML experiment file")
    p.add_argument("--out", type=output_arg, required=True, help="output folder")
    p.add_argument("--arenas", type=lambda s: tuple(s.split(",")), help="e.g. arena1,arena2")
    p.add_argument("--seeds", type=_ints, help="training seeds, e.g. 0,1,2")
    p.add_argument("--train-steps", type=int, help="Q-learning updates per table")
    p.add_argument("--runs", type=int, help="runs per condition")
    p.add_argument("--max-steps", type=int, help="cap of a run (censored beyond)")
    p.add_argument("--powers", type=_floats, help="LWR powers, e.g. 1,2,3")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    p.add_argument(
        "--full",
        action="store_true",
        help="with no experiment settings, run the thesis-scale default protocol (hours)",
    )
    p.add_argument(
        "--cluster",
        default=None,
        metavar="SPEC",
        help="'local' (Dask on 127.0.0.1) or tcp://HOST:PORT",
    )
    return p


def load_experiment(path: Path) -> dict:
    """Read a TOML experiment file: a ``[protocol]`` table of ProtocolConfig fields."""
    from qlwr.experiments.protocol import ProtocolConfig

    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"experiment file {path}: not UTF-8 text (byte {exc.start}); expected a TOML file"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"experiment file {path}: TOML syntax: {exc}") from exc
    unknown = sorted(set(data) - {"protocol"})
    if unknown:
        raise ValueError(f"experiment file {path}: unknown tables {unknown}; expected [protocol]")
    proto = data.get("protocol", {})
    fields = ProtocolConfig.__dataclass_fields__
    for key, value in proto.items():
        if key not in fields:
            raise ValueError(
                f"experiment file {path}: protocol.{key}: unknown key; expected one of "
                f"{sorted(fields)}"
            )
        default = getattr(ProtocolConfig(), key)
        ok = (
            isinstance(value, (list, str))  # optional (default none): ProtocolConfig checks it
            if default is None
            else isinstance(value, list)
            if isinstance(default, tuple)
            else (
                isinstance(value, (int, float)) and not isinstance(value, bool)
                if isinstance(default, (int, float)) and not isinstance(default, bool)
                else isinstance(value, type(default))
            )
        )
        if not ok:
            raise ValueError(
                f"experiment file {path}: protocol.{key}: expected "
                f"{'a list' if isinstance(default, tuple) else type(default).__name__}, "
                f"got {value!r}"
            )
    return proto


def run(args: argparse.Namespace) -> int:
    from qlwr.experiments.protocol import ProtocolConfig
    from qlwr.experiments.reproduce import reproduce

    values = load_experiment(args.experiment) if args.experiment else {}
    flags = {
        "arenas": args.arenas,
        "seeds": args.seeds,
        "train_steps": args.train_steps,
        "runs": args.runs,
        "max_steps": args.max_steps,
        "powers": args.powers,
    }
    values.update({k: v for k, v in flags.items() if v is not None})
    if not values and not args.full:
        where = f"experiment file {args.experiment}" if args.experiment else "qlwr evaluate"
        raise ValueError(
            f"{where}: no [protocol] settings; that would run the thesis-scale default "
            "(5 seeds x 650 M updates, hours); set some fields, or pass --full to mean it"
        )
    cfg = ProtocolConfig.from_dict(values)
    report = reproduce(
        args.out,
        cfg,
        cluster=args.cluster,
        resume=args.resume,
        command=getattr(args, "command_line", None),
    )
    print(f"results: {args.out / 'results.sqlite'}; report: {report}", file=sys.stderr)
    return 0
