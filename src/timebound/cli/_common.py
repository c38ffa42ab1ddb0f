"""What every subcommand of ``timebound`` shares: the exit codes, the option groups declared
once (plugins, executor, fresh, progress), and the handling of output errors."""

from __future__ import annotations

import argparse
import sys

from ..outputs import OutputPathError

# Exit codes of every subcommand (documented in --help and the README).
EXIT_OK = 0  # done, and every run / claim / bound as expected
EXIT_FAILED = 1  # done, but a run failed (diverged, non-finite, left its domain), a claim regressed or a bound was violated
EXIT_USAGE = 2  # bad command line or bad input (scenario, campaign, paper id): nothing was computed
EXIT_OUTPUT = 3  # the output location cannot be written (checked before computing), or writing failed
EXIT_VACUOUS = 4  # verify / falsify: nothing was checked (the bound applies to no run)
EXIT_INCONCLUSIVE = 5  # verify / falsify: no violation, but a checked run could not be decided; certify: undecided

EXIT_CODES_HELP = """exit codes:
  0  done; every run ok, every claim as expected; verify/falsify: at least one run was
     checked and every checked run held its bound; certify: proved/certified everywhere
  1  done, but a run failed (diverged, non-finite, left its domain), a claim expected to
     hold failed, or a bound was violated (whatever the violation's diagnosed cause)
  2  bad command line or bad input (scenario file, campaign, paper id), or saved signals
     larger than the memory limit ($TIMEBOUND_MAX_OUTPUT_BYTES); nothing computed
  3  the output location cannot be written (checked before any computing: read-only
     folder, a parent that is a file, a folder given as a file path), or a write failed
  4  verify/falsify: vacuous -- nothing was checked (no run had an applicable bound)
  5  verify/falsify: inconclusive -- no violation, but a checked run was not decided;
     certify: undecided -- part of a region or box neither proved nor refuted
"""

#: keyword arguments of ``add_parser`` for a subcommand whose help ends with the exit codes
EXIT_HELP = {"epilog": EXIT_CODES_HELP, "formatter_class": argparse.RawDescriptionHelpFormatter}

#: where a job's work runs, the same words for verify, falsify and tune
EXECUTORS = ("inprocess", "ray")


def input_error(message) -> int:
    """Print a bad input (``error: <message>``) to standard error as plain text: no markup
    (a message may hold ``[...]``), no wrapping (a path stays on one line); the exit code 2."""
    print(f"error: {message}", file=sys.stderr)
    return EXIT_USAGE


def output_error(exc: OSError) -> int:
    """Print an unwritable output location or a failed write; the exit code 3."""
    if isinstance(exc, OutputPathError):
        print(f"error: {exc}", file=sys.stderr)
    else:
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"error: I/O error on{where}: {exc.strerror or exc}", file=sys.stderr)
    return EXIT_OUTPUT


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return value


def add_plugin_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (a module name, looked for in the current directory first, or a .py path), so that "
        "its @timebound.scenarios.register_block types can be used; repeatable",
    )


def add_job_options(p: argparse.ArgumentParser, *, what: str, progress: str) -> None:
    """The options of a long job (verify, falsify, tune): ``--executor``, ``--ray-address``,
    ``--fresh`` and ``--no-progress``. ``what``: what the executor runs (chunks, batches,
    trials); ``progress``: what ``--no-progress`` turns off."""
    p.add_argument("--executor", choices=EXECUTORS, default="inprocess", help=f"where {what} run (default: this process)")
    p.add_argument("--ray-address", help="address of a running Ray cluster (default: start a local one)")
    p.add_argument("--fresh", action="store_true", help="discard earlier results in the output folder")
    p.add_argument("--no-progress", action="store_true", help=f"no {progress}")
