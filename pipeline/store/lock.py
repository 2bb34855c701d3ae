"""StoreLock: one sweep at a time per store, an exclusive flock (through `filelock`) on the file `PATH.lock`."""

from __future__ import annotations

import errno
import os
import socket
from pathlib import Path
from typing import Self

import filelock

from pipeline.store.errors import refusal

# Every lock this process holds: filelock releases a lock whose object is collected, and a StoreLock entered
# and dropped without __exit__ must stay held until it is exited or the process ends (as an open descriptor did).
_HELD: set[StoreLock] = set()


class StoreLock:
    """One sweep at a time per store: a second writer would interleave chunk writes with the first.

    The lock is an exclusive flock(2) on a file beside the store (`PATH.lock`), taken through filelock's native
    Unix lock with its soft (marker file) fallback off; the file also holds the owner's host and pid for the
    error message. The kernel drops a flock when its process dies, however it dies, so a lock left by a dead
    process is free without anyone judging it stale, and taking it is one atomic call: of any number of
    processes racing for the same file, exactly one gets it. flock works across hosts on NFSv4 and on local
    file systems; where the file system has no locks the sweep stops with one line saying so (filelock would
    otherwise fall back to a marker file, which a killed process leaves held).
    """

    ATTEMPTS = 20

    def __init__(self, store: Path):
        self.store = Path(store)
        self.path = Path(f"{self.store.resolve()}.lock")
        self._lock: filelock.BaseFileLock | None = None

    @property
    def owned(self) -> bool:
        return self._lock is not None

    def __enter__(self) -> Self:
        for _ in range(self.ATTEMPTS):
            lock = filelock.FileLock(self.path, timeout=0, thread_local=False, fallback_to_soft=False,
                                     on_acquired=_write_owner)
            try:
                lock.acquire()
            except filelock.Timeout:
                owner = _read_owner(self.path)
                if owner is None:
                    # The previous owner unlinks the file before it lets go: the inode filelock opened was gone
                    # once it was locked. Only the file at the path counts: try again.
                    continue
                raise refusal(f"{self.store}: in use by another sweep ({owner or 'unknown'}); wait for it to"
                              f" finish or use another --store") from None
            except OSError as exc:
                if exc.errno in (errno.ENOSYS, errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL):
                    raise refusal(f"{self.store}: cannot lock {self.path} ({exc.strerror}); this file system may"
                                  f" not support locks: put the store on a local disk") from None
                raise refusal(f"{self.store}: cannot create its lock file {self.path}"
                              f" ({exc.strerror or exc})") from None
            except NotImplementedError as exc:  # flock missing altogether
                raise refusal(f"{self.store}: cannot lock {self.path} ({exc}); this file system may not support"
                              f" locks: put the store on a local disk") from None
            self._lock = lock
            _HELD.add(self)
            return self
        raise refusal(f"{self.store}: could not take its lock {self.path} (it keeps being replaced)")

    def __exit__(self, *exc) -> None:
        if self._lock is not None:
            # Unlink while still holding the lock, then release: a waiter that opened this file sees it is no
            # longer at the path and starts over.
            self.path.unlink(missing_ok=True)
            self._lock.release()
            self._lock = None
            _HELD.discard(self)


def _write_owner(fd: int) -> None:
    """On taking the lock: the file says who holds it ('host pid')."""
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{socket.gethostname()} {os.getpid()}".encode(), 0)


def _read_owner(path: Path) -> str | None:
    """The 'host pid' the lock file at `path` holds (empty while its owner has not written it yet; None if
    there is no file at the path)."""
    try:
        return path.read_bytes()[:256].decode(errors="replace").strip()
    except FileNotFoundError:
        return None
    except OSError:
        return ""
