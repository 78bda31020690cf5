"""The ``qlwr`` command. Each subcommand lives in a module of this package that
defines ``add_parser(subparsers)`` and ``run(args) -> int``."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

COMMANDS = (
    "demo",
    "reproduce",
    "train",
    "evaluate",
    "tune",
    "diagnose",
    "acceptance",
    "sensitivity",
    "study",
    "curves",
    "robustness",
    "report",
    "view",
    "arenas",
    "bench",
    "warmup",
)


def check_lowest(args: argparse.Namespace, lowest: dict[str, int]) -> None:
    """Refuse a numeric option below its lowest value, naming it as typed."""
    for name, low in lowest.items():
        value = getattr(args, name, None)
        if value is not None and value < low:
            flag = "--" + name.replace("_", "-")
            raise ValueError(f"{flag}: expected an integer >= {low:,}, got {value:,}")


def output_arg(text: str) -> Path:
    """The argparse type of an option that names an output file or folder: the path
    :func:`qlwr._files.output_path` finds (``a/../b`` is ``b``); an empty name is refused
    (it would mean the current folder)."""
    from qlwr._files import output_path

    if not text:
        raise argparse.ArgumentTypeError("expected a file or folder name, got an empty string")
    return output_path(text)


def check_out_folder(args: argparse.Namespace) -> None:
    """Refuse an ``--out`` folder that is an existing file, before any work."""
    out = getattr(args, "out", None)
    if isinstance(out, Path) and out.exists() and not out.is_dir():
        raise ValueError(
            f"--out {out}: an existing file, not a folder; expected a folder name (nothing "
            "was written)"
        )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    from qlwr._version import __version__

    parser = argparse.ArgumentParser(
        prog="qlwr",
        description="Q-learning with locally weighted regression on a simulated TJ Pro robot.",
    )
    parser.add_argument("--version", action="version", version=f"qlwr {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module_name = f"qlwr.cli.{name}_cmd"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qlwr`` console script."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    # The command as typed, for the records a command leaves (a reproduction's run.json).
    args.command_line = ["qlwr", *argv]
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        check_out_folder(args)
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError) as exc:
        print(f"qlwr {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (RuntimeError, ImportError, OSError) as exc:
        print(f"qlwr {args.command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
