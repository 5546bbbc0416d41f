"""Command line: ``mustpass solve | train | evaluate | info | plot | solvers | serve | generate | label | dataset``.

Each sub-command only parses arguments and calls the library; one module per group:
:mod:`~mustpass.cli.solve`, :mod:`~mustpass.cli.learn` (train, evaluate),
:mod:`~mustpass.cli.info` (info, plot, solvers), :mod:`~mustpass.cli.serve` and
:mod:`~mustpass.cli.data` (generate, label, dataset). Exit codes: 0 when a walk is
returned, 1 when none exists or none was found in time (the status says which), 2
for bad usage or bad input (one line on stderr, no traceback).

::

    from mustpass.cli import main
    main(["solve", "examples/figure3.json", "--start", "3", "--end", "1", "--mandatory", "0,6"])

No library module imports this package: only the ``mustpass`` entry point and
``python -m mustpass`` do.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from mustpass.cli import data, info, learn, serve, solve
from mustpass.cli._common import Parser, UsageError, VersionAction
from mustpass.cli.data import cmd_dataset, cmd_generate, cmd_label
from mustpass.cli.info import cmd_info, cmd_plot, cmd_solvers
from mustpass.cli.learn import ARCH_DEFAULTS, ARCHS, LOSSES, cmd_evaluate, cmd_train
from mustpass.cli.serve import cmd_serve
from mustpass.cli.solve import cmd_solve
from mustpass.errors import MustpassError

__all__ = ["main", "ARCHS", "LOSSES", "ARCH_DEFAULTS", "cmd_solve", "cmd_train", "cmd_evaluate", "cmd_info",
           "cmd_plot", "cmd_solvers", "cmd_serve", "cmd_generate", "cmd_label", "cmd_dataset"]


def _parser() -> argparse.ArgumentParser:
    """The ``mustpass`` parser with every sub-command (built without importing torch)."""
    p = Parser(prog="mustpass", description="Shortest walks through mandatory nodes.")
    p.add_argument("--version", action=VersionAction, help="show program's version number and exit")
    sub = p.add_subparsers(dest="command", required=True)
    solve.register(sub)
    learn.register(sub)  # train, evaluate
    info.register(sub)  # info, plot, solvers
    serve.register(sub)
    data.register(sub)  # generate, label, dataset
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: ``sys.argv[1:]``); returns the exit code."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed usage and the error
        return int(e.code or 0)
    try:
        return int(args.func(args))
    except MustpassError as e:
        prog = e.prog if isinstance(e, UsageError) and e.prog else "mustpass"
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mustpass: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
