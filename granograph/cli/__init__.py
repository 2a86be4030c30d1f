"""The ``granograph`` command line: a thin layer over the library.

Each subcommand lives in its own module with ``register(subparsers)`` that
adds its parser and sets ``func`` to a function ``(args) -> int``.

A subcommand that draws figures sets ``figures=True`` among its parser's
defaults; :func:`main` then picks matplotlib's Agg backend before anything
imports pyplot (the CLI writes figure files and never opens a window, so a
batch run needs no display). The CLI is the application here: the library
itself never picks a backend.

Errors: one line on stderr naming the problem; exit 2 for bad usage
(including invalid parameter values), 1 for failures (unreadable input,
no convergence). ``--debug`` shows the traceback instead.
"""
from __future__ import annotations

import argparse
import sys

from ..errors import FormatError, GranographError, ValidationError

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"granograph: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from .._provenance import VERSION
    from . import analyze, convert, fne, generate, info, plot, reproduce

    p = _Parser(prog="granograph", description="Statistical mechanics of static granular packings.")
    p.add_argument("--version", action="version", version=f"granograph {VERSION}")
    p.add_argument("--debug", action="store_true", help="show the full traceback on errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for module in (generate, info, convert, analyze, reproduce, plot, fne):
        module.register(sub)
    return p


def _batch_backend() -> None:
    """Agg for matplotlib, unless pyplot is loaded already (a caller in this process keeps its backend and figures)."""
    if "matplotlib.pyplot" not in sys.modules:
        import matplotlib

        matplotlib.use("Agg")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "figures", False):
        _batch_backend()
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("granograph: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except Exception as exc:
        if args.debug:
            raise
        code = 2 if isinstance(exc, ValidationError) and not isinstance(exc, FormatError) else 1
        if isinstance(exc, GranographError):
            msg = str(exc)
        elif isinstance(exc, OSError):
            msg = f"{exc.strerror or exc}: {exc.filename}" if getattr(exc, "filename", None) else str(exc)
        else:
            msg = f"internal error ({type(exc).__name__}: {exc}); rerun with --debug and report it"
        print(f"granograph: error: {msg}", file=sys.stderr)
        return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
