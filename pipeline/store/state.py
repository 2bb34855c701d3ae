"""Read-back for the sweep: what the store holds per point and diagram (StoredState), a point's stored solution."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr

from pipeline.store.journal import JOURNAL, journal_layout, read_journal
from pipeline.store.layout import open_arrays
from pipeline.store.schema import WARM_GROUP, hash_ints


@dataclass
class StoredState:
    point_hash: np.ndarray
    status: np.ndarray  # codes
    trim_hash: np.ndarray  # (weight, ambient axes, variant if any)
    rho: np.ndarray
    swept_back: np.ndarray
    reference_hash: np.ndarray  # per diagram (point dimensions but kappa)
    reference_status: np.ndarray
    h_c_ft: np.ndarray
    V_c_kn: np.ndarray
    h_low_ft: np.ndarray
    h_high_ft: np.ndarray
    h_high_open: np.ndarray


def read_state(path: Path, journal: bool = False) -> StoredState:
    """What the store holds (hashes as uint64, 0 for none); with `journal`, as it will be once the writer has
    replayed the journal a crashed run left (what `--dry-run` must count)."""
    g = zarr.open_group(path, mode="r")
    trim = hash_ints(g["trim_hash"][...])

    def arr(name):
        return np.asarray(g[name][...])

    state = StoredState(hash_ints(g["point_hash"][...]), arr("status"), trim,
                        arr("rho"), arr("swept_back"), hash_ints(g["reference_hash"][...]), arr("reference_status"),
                        arr("h_c_ft"), arr("V_c_kn"), arr("h_low_ft"), arr("h_high_ft"), arr("h_high_open"))
    if journal:
        for idx, values in read_journal(Path(path) / JOURNAL, journal_layout(open_arrays(path, "r"))):
            for name in ("point_hash", "status", "rho", "swept_back"):  # later records win, as in the replay
                getattr(state, name)[idx] = values[name]
    return state


@dataclass(frozen=True)
class StoredSolution:
    """A point's stored NLP solution: the mesh that passed and the vectors, padded with NaN to the store's
    largest NLP (the sweep layer cuts them to the mesh's own sizes: pipeline/sweep/warm.py)."""

    nodes: int
    delay_nodes: int
    grading: float
    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


def read_solution(path: Path, index: tuple[int, ...]) -> StoredSolution | None:
    """The stored solution of a point (None where it has no mesh of 3 or more nodes)."""
    g = zarr.open_group(path, mode="r")
    nodes = int(g["mesh_nodes"][index])
    if nodes < 3:
        return None
    warm = g[WARM_GROUP]
    return StoredSolution(nodes, int(g["mesh_delay_nodes"][index]), float(g["mesh_grading"][index]),
                          np.asarray(warm["warm_w"][index]), np.asarray(warm["warm_lam_x"][index]),
                          np.asarray(warm["warm_lam_g"][index]))
