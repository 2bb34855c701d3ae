"""The `hv` command's entry point: parse, check every number and path, run the subcommand, and turn each
expected error into one line and its exit code (pipeline/errors.py)."""

from __future__ import annotations

import gc
import sys
import warnings
from collections.abc import Sequence

from pipeline.cli.args import check_args
from pipeline.cli.parser import build_parser
from pipeline.errors import (
    EXIT_INTERRUPTED,
    EXIT_SCHEDULER,
    EXIT_USAGE,
    EXIT_WRITE,
    WRITE_ERRNOS,
    SchedulerUnreachable,
    UsageError,
)

__all__ = ["EXIT_INTERRUPTED", "EXIT_SCHEDULER", "EXIT_WRITE", "build_parser", "entry", "main"]


# hv writes Zarr v3 stores with consolidated metadata on purpose (plain xarray.open_zarr reads them fast), and
# zarr warns of it at every write. The writers silence it around their calls, but a Ctrl-C that unwinds such a
# block while zarr's I/O thread still finishes the write let the warning through (seen in CI's end-to-end stage).
CONSOLIDATED_WARNING = "Consolidated metadata is currently not part"


def main(argv: Sequence[str] | None = None) -> int:
    from model.params import ConfigError

    warnings.filterwarnings("ignore", message=CONSOLIDATED_WARNING)
    args = build_parser().parse_args(argv)
    try:
        check_args(args)  # every number and output path, before anything is loaded, solved or written
        return args.func(args)
    except (ConfigError, UsageError) as exc:
        print(f"hv: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SchedulerUnreachable as exc:
        print(f"hv: error: {exc}", file=sys.stderr)
        return EXIT_SCHEDULER
    except KeyboardInterrupt:
        print("hv: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        if exc.errno not in WRITE_ERRNOS:
            raise
        target = exc.filename or getattr(args, "store", None) or getattr(args, "out", None) or "a file"
        print(f"hv: error: writing {target}: {exc.strerror}; what was stored before stays valid:"
              f" make room and run again (a sweep resumes where it stopped)", file=sys.stderr)
        return EXIT_WRITE


def entry(argv: Sequence[str] | None = None) -> int:
    """The installed `hv` command: main, then no last garbage collections. A sweep's driver holds hundreds of
    thousands of objects (the graph, the store's arrays, CasADi's); the interpreter's exit collects through all
    of them several times, about 0.8 s of a `hv sweep` on 2 cores (perf, docs/measurements.md session 19), while
    every file is already written and closed. Frozen objects are left to the operating system."""
    code = main(argv)
    gc.freeze()
    return code


if __name__ == "__main__":
    sys.exit(entry())
