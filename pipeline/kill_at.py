"""A test-only fault: the driver and its cluster killed outright (SIGKILL to the process group) at a named stage
of a run, so that a test can show a resume equals an uninterrupted run whatever the moment of the kill
(tests/test_resume_equivalence.py).

Inert unless HV_TEST_KILL_AT is set, to `STAGE` or `STAGE:N` (the N-th time the stage is reached, 1 if not
given). The stages: `reference` (a reference search's result written), `point` (a chain's point journalled),
`back` (a sweep back's results journalled, its chain not yet marked complete), `mark` (a chunk of a chain's points
marked complete), `flush` (journalled results half moved into the arrays). Imports nothing but the standard
library: the store and the sweep both call it.
"""

from __future__ import annotations

import os
import signal
from collections import Counter

VARIABLE = "HV_TEST_KILL_AT"
STAGES = ("reference", "point", "back", "mark", "flush")
_seen: Counter = Counter()


def reached(stage: str) -> None:
    """Count one more time `stage` is reached; kill the whole process group at the one HV_TEST_KILL_AT names."""
    wanted = os.environ.get(VARIABLE)
    if not wanted:
        return
    name, _, nth = wanted.partition(":")
    if name not in STAGES:  # a typo would otherwise make a test pass without ever killing
        raise ValueError(f"{VARIABLE}={wanted}: not one of {', '.join(STAGES)}")
    if name != stage:
        return
    _seen[stage] += 1
    if _seen[stage] == int(nth or 1):
        # The group, not only this process: the workers die with the driver, as in a node's crash or an OOM
        # kill of the job, and nothing gets to clean up (no close, no journal removed, no lock released).
        os.killpg(os.getpgid(0), signal.SIGKILL)
