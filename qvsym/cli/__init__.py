"""The ``qvsym`` command line.

Every subcommand lives in its own module ``qvsym.cli.<name>`` exposing ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Shared options (MODEL, ``--set``,
``--json``, ``--plot``, ``--quiet``) come from :mod:`qvsym.cli.common`.

Exit codes: 0 success; 2 bad input (one line on stderr, no traceback); 1 a numerical
failure that was reported (what was computed is saved).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from qvsym.errors import QvsymError

COMMANDS = ["generate", "frc", "simulate", "classify", "bifurcation", "study", "verify",
            "map", "reproduce", "bench", "loci"]
COMMANDS.append("modes")
COMMANDS.append("road")
COMMANDS.append("torus")
COMMANDS.append("solutions")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one clear line, exit 2 (argparse's own convention)
        self.exit(2, f"qvsym: error: {message} (see `{self.prog} --help`)\n")


def build_parser():
    parser = _Parser(prog="qvsym", description="Nonlinear vibration of vehicle suspensions: "
                     "exact IHBM from SymPy, Newmark verification, nonlinear-dynamics analysis.")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"qvsym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue
            raise
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None) -> int:
    if "matplotlib" not in sys.modules:
        # the command line only writes figure files: a non-interactive backend, chosen
        # before matplotlib is first imported (an explicit MPLBACKEND wins)
        os.environ.setdefault("MPLBACKEND", "Agg")
    from .common import join_negative_values

    parser = build_parser()
    args = parser.parse_args(join_negative_values(sys.argv[1:] if argv is None else list(argv)))
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0
    try:
        return int(args._run(args) or 0)
    except QvsymError as exc:
        from .common import cli_wording

        msg = cli_wording(str(exc).splitlines()[0]) if str(exc) else type(exc).__name__
        print(f"qvsym: error: {msg}", file=sys.stderr)
        partial = getattr(exc, "saved", None)
        if partial:
            print(f"qvsym: partial results saved to {partial}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("qvsym: interrupted", file=sys.stderr)
        return 130
