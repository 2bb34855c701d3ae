"""Every error type the pipeline raises on bad input or an unreachable cluster, and the `hv` exit codes."""

from __future__ import annotations

import errno
import textwrap

from model.params import ConfigError

EXIT_OK = 0
EXIT_CRASHED = 1  # a point crashed (a sweep), or findings (hv verify)
EXIT_USAGE = 2  # bad input: one line naming the option, key or file; nothing created or changed
EXIT_SCHEDULER = 3
EXIT_WRITE = 4
EXIT_FAIL_ON = 5  # hv sweep --fail-on: a named status, category or flag is in the store after the run
EXIT_INTERRUPTED = 130
EXIT_MEANINGS = {
    EXIT_OK: "done", EXIT_CRASHED: "a point crashed",
    EXIT_USAGE: "bad input (one line naming the option, key or file; nothing created or changed)",
    EXIT_SCHEDULER: "no scheduler answered at --scheduler (with --slurm: no sbatch, or no worker joined)",
    EXIT_WRITE: "a write failed (disk full, file size limit: what was stored before stays valid, run again to resume)",
    EXIT_FAIL_ON: "hv sweep --fail-on found a named status or flag",
    EXIT_INTERRUPTED: "interrupted (the store stays valid and resumable)",
}
# The codes each command can give (its --help lists those only): hv run has no --scheduler and no --fail-on, and
# the calibration study exits 0 once its table is printed (a candidate's failure is a row of it).
RUN_EXIT_CODES = (EXIT_OK, EXIT_CRASHED, EXIT_USAGE, EXIT_WRITE, EXIT_INTERRUPTED)
STUDY_EXIT_CODES = (EXIT_OK, EXIT_USAGE, EXIT_SCHEDULER, EXIT_WRITE, EXIT_INTERRUPTED)


def exit_codes_text(codes=tuple(EXIT_MEANINGS)) -> str:
    """The exit codes' paragraph of a --help, wrapped (hv's help formatter keeps an epilog's lines as given)."""
    return textwrap.fill("exit codes: " + "; ".join(f"{code} {EXIT_MEANINGS[code]}" for code in codes), 110)


EXIT_CODES = exit_codes_text()
# Write failures reported in one line: the disk or a quota is full, or a file size limit was reached.
WRITE_ERRNOS = frozenset((errno.ENOSPC, errno.EDQUOT, errno.EFBIG))


class UsageError(ValueError):
    """A bad command-line value (the message names the option)."""


class SchedulerUnreachable(ConnectionError):
    """No dask scheduler answered at --scheduler within the connect timeout (its own exit code)."""


class SpecError(ConfigError):
    """A sweep specification that cannot run; the message names the file and the key."""


class AnalysisError(ConfigError):
    """A store or selection that cannot be analysed (the message names the file or option; `hv` exits 2)."""
