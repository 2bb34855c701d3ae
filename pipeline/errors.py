"""Every error type the pipeline raises on bad input or an unreachable cluster, and the `hv` exit codes."""

from __future__ import annotations

import errno

from model.params import ConfigError

EXIT_OK = 0
EXIT_CRASHED = 1  # a point crashed (a sweep), or findings (hv verify)
EXIT_USAGE = 2  # bad input: one line naming the option, key or file; nothing created or changed
EXIT_SCHEDULER = 3
EXIT_WRITE = 4
EXIT_FAIL_ON = 5  # hv sweep --fail-on: a named status, category or flag is in the store after the run
EXIT_INTERRUPTED = 130
EXIT_CODES = """exit codes: 0 done; 1 a point crashed; 2 bad input (one line naming the option, key or file; nothing
created or changed); 3 no scheduler answered at --scheduler; 4 a write failed (disk full, file size limit:
what was stored before stays valid, run again to resume); 5 hv sweep --fail-on found a named status or flag;
130 interrupted (the store stays valid and resumable)"""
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
