"""The store's layout for perturbation and Monte Carlo grids, point writes and read-back (no solves)."""

import json
import logging
import multiprocessing
import os
import pickle
import socket
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
import zarr
from helpers import run_main

from model.ocp.problem import Structure
from model.ocp.result import PointResult, WarmStart
from model.ocp.transcription import nlp_dimensions
from pipeline.errors import SpecError
from pipeline.store.compat import prepare
from pipeline.store.journal import encode_record, read_journal
from pipeline.store.layout import store_attrs
from pipeline.store.lock import StoreLock
from pipeline.store.schema import CODE, REFERENCE_CODE
from pipeline.store.state import read_state
from pipeline.store.writer import StoreWriter
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec
from pipeline.sweep.tasks import PointOutput
from pipeline.sweep.warm import read_warm

AXES = {"case": ["oei", "aei"], "weight_lb": [13000, 14000], "omega_min": [0.78], "kappa_deg": [0, 45, 90]}


def grid_for(tmp_path, **extra):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "layout", "axes": AXES, **extra}))
    return build_grid(load_spec(path), path)


def test_perturbation_store_layout_and_point_round_trip(tmp_path):
    grid = grid_for(tmp_path, perturbations={"K_ind": [1.2, 1.05], "c_d": [0.03]},
                    reference={"h_c_ft": {"oei": 40, "aei": {13000: 90, 14000: 100}}})
    store = tmp_path / "p.zarr"
    assert prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    assert not prepare(store, grid, {})  # second time: checked, not recreated
    ds = xr.open_zarr(store).load()
    assert ds.status.dims == ("case", "weight_lb", "omega_min", "delay_s", "nodes", "perturbation", "kappa_deg")
    assert list(ds.perturbation.values) == ["nominal", "K_ind=1.2", "K_ind=1.05", "c_d=0.03"]
    assert list(ds.perturbation_parameter.values) == ["none", "K_ind", "K_ind", "c_d"]
    # One reference point per diagram (every point dimension but kappa), here fixed by the spec.
    assert ds.h_c_ft.dims == ds.status.dims[:-1]
    assert np.all(ds.h_c_ft.sel(case="aei", weight_lb=14000).values == 100.0)
    assert np.all(ds.h_c_ft.sel(case="oei", weight_lb=13000).values == 40.0)
    assert np.all(ds.reference_status.values == REFERENCE_CODE["fixed"])
    assert int(ds.status.max()) == CODE["not_run"] == 0 and np.all(np.isnan(ds.h0_ft.values))
    assert ds.trim_status.dims == ("weight_lb", "perturbation", "trim_speed_kn")

    structure = Structure(nodes=11)
    _, n_w, n_g = nlp_dimensions(structure)
    warm = WarmStart(structure, np.arange(n_w, dtype=float), np.ones(n_w), np.full(n_g, 2.0))
    result = PointResult(status="unverified", h0_ft=71.5, V0_kn=13.9, rho=0.5, iterations=17,
                         ipopt_status="Solve_Succeeded",
                         mesh={"nodes": 11, "delay_nodes": 0, "grading": 1.6}, warm=warm)
    idx = (1, 0, 0, 0, 0, 2, 1)
    writer = StoreWriter(store)
    writer.write_point(PointOutput(idx, 42, result, warm, "host:1"))
    writer.close()
    ds = xr.open_zarr(store).load()
    point = ds.isel(case=1, weight_lb=0, omega_min=0, delay_s=0, nodes=0, perturbation=2, kappa_deg=1)
    assert point.status.item() == CODE["unverified"] and point.h0_ft.item() == 71.5 and point.iterations.item() == 17
    assert point.point_hash.item() == f"{42:016x}" and point.mesh_grading.item() == 1.6
    assert int(np.sum(ds.status.values != 0)) == 1
    state = read_state(store)
    assert state.status[idx] == CODE["unverified"] and state.point_hash[idx] == 42
    back = read_warm(store, idx, constant_nacelle=False)
    assert back.structure == Structure(nodes=11, grading=1.6)
    assert np.array_equal(back.w, warm.w) and np.array_equal(back.lam_g, warm.lam_g)
    assert read_warm(store, (0,) * 7, constant_nacelle=False) is None


def test_monte_carlo_store_records_the_samples(tmp_path):
    grid = grid_for(tmp_path, monte_carlo={"samples": 5, "seed": 1, "parameters": {
        "eta_p": {"distribution": "uniform", "low": 0.9, "high": 1.0}}})
    store = tmp_path / "mc.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    ds = xr.open_zarr(store)
    # The nominal member first (sample 0, marked), then the 5 draws.
    assert ds.sizes["sample"] == 6 and list(ds["sample"].values) == list(range(6))
    assert list(ds.sample_is_nominal.values) == [1, 0, 0, 0, 0, 0]
    assert np.allclose(ds.sample_eta_p.values, [v.overrides["eta_p"] for v in grid.variants])
    assert ds.sample_eta_p.values[0] == grid.vehicle.values["eta_p"]
    # Chunked along sample (at most SAMPLE_CHUNK samples a chunk), the whole kappa axis in each.
    assert ds.h0_ft.encoding["chunks"][5] <= 64 and ds.h0_ft.encoding["chunks"][-1] == ds.sizes["kappa_deg"]
    assert json.loads(ds.attrs["spec"])["monte_carlo"]["seed"] == 1
    assert ds.attrs["code_fingerprint"] == "f" * 64


def test_writing_into_an_existing_store_never_recreates_it(tmp_path):
    grid = grid_for(tmp_path)
    store = tmp_path / "s.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    writer = StoreWriter(store)
    writer.write_point(PointOutput((0, 0, 0, 0, 0, 0), 7, PointResult(status="infeasible"), None, "w"))
    writer.close()
    prepare(store, grid, store_attrs(grid, "g" * 64, "h" * 64))
    assert read_state(store).status[0, 0, 0, 0, 0, 0] == CODE["infeasible"]
    assert xr.open_zarr(store).attrs["code_fingerprint"] == "f" * 64  # attributes change only when a run finishes


@pytest.mark.reliability
def test_results_journalled_before_a_crash_are_replayed_by_the_next_writer(tmp_path):
    grid = grid_for(tmp_path)
    store = tmp_path / "j.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    writer = StoreWriter(store, flush_interval_s=1e9)
    writer.write_point(PointOutput((1, 1, 0, 0, 0, 2), 9, PointResult(status="verified", h0_ft=80.0), None, "w"))
    writer.write_point(PointOutput((0, 1, 0, 0, 0, 0), 8, PointResult(status="iteration_limit"), None, "w"))
    writer._journal.write(b"\x10\x00\x00")  # a record cut short as the process died
    writer._journal.flush()
    assert read_state(store).status.max() == 0  # nothing moved into the arrays yet: the 'crash' comes now
    again = StoreWriter(store)
    assert again.replayed == 2
    state = read_state(store)
    assert state.status[1, 1, 0, 0, 0, 2] == CODE["verified"] and state.point_hash[0, 1, 0, 0, 0, 0] == 8
    assert state.status[0, 1, 0, 0, 0, 0] == CODE["iteration_limit"] and int((state.status != 0).sum()) == 2
    again.close()
    assert not (store / StoreWriter.JOURNAL).exists()
    assert xr.open_zarr(store).h0_ft.values[1, 1, 0, 0, 0, 2] == 80.0


@pytest.mark.reliability
def test_one_sweep_at_a_time_per_store_and_stale_locks_are_taken_over(tmp_path):
    store = tmp_path / "s.zarr"
    with StoreLock(store) as lock:
        assert lock.path.read_text() == f"{socket.gethostname()} {os.getpid()}"
        with pytest.raises(SpecError) as err:
            StoreLock(store).__enter__()
        message = str(err.value)
        assert message.startswith(f"{store}: in use by another sweep ({socket.gethostname()} {os.getpid()})")
        assert "\n" not in message
    assert not lock.path.exists()
    lock.path.write_text(f"{socket.gethostname()} 999999999")  # left by a process that no longer exists
    with StoreLock(store) as again:
        assert again.path.read_text() == f"{socket.gethostname()} {os.getpid()}"
    assert not lock.path.exists()


def _hold_then_die(store: str, held, die) -> None:
    StoreLock(Path(store)).__enter__()
    held.set()
    die.wait(20)
    os._exit(0)  # no release, no cleanup: as a killed sweep leaves its lock


@pytest.mark.reliability
def test_a_lock_held_by_another_live_process_is_refused_and_free_once_it_dies(tmp_path):
    ctx = multiprocessing.get_context("fork")
    store = tmp_path / "s.zarr"
    held, die = ctx.Event(), ctx.Event()
    proc = ctx.Process(target=_hold_then_die, args=(str(store), held, die))
    proc.start()
    assert held.wait(20)
    with pytest.raises(SpecError, match=f"{store}: in use by another sweep \\({socket.gethostname()} {proc.pid}\\)"):
        StoreLock(store).__enter__()
    die.set()
    proc.join(20)
    assert Path(f"{store}.lock").read_text() == f"{socket.gethostname()} {proc.pid}"  # left behind
    with StoreLock(store) as lock:
        assert lock.path.read_text() == f"{socket.gethostname()} {os.getpid()}"


def _contend(rank: int, trials: list[tuple[str, int]], barrier, results) -> None:
    """One racing process: in each trial it takes part if its rank is below the trial's number of
    contenders, tries the lock the moment the barrier opens, and holds it until every contender has tried."""
    for store, contenders in trials:
        barrier.wait()
        lock = None
        if rank < contenders:
            try:
                lock = StoreLock(Path(store)).__enter__()
                results.put((store, rank, "won"))
            except Exception as exc:  # noqa: BLE001 - reported, so a broken lock fails the test instead of hanging it
                results.put((store, rank, str(exc) if isinstance(exc, SpecError) else repr(exc)))
        barrier.wait()
        if lock is not None:
            lock.__exit__(None, None, None)


@pytest.mark.reliability
def test_processes_racing_for_a_stale_lock_never_both_win(tmp_path):
    ctx = multiprocessing.get_context("fork")  # forked: the racers need no second import of the pipeline
    trials = [(str(tmp_path / f"s{t}.zarr"), 2 + t % 3) for t in range(300)]  # 2, 3 or 4 contenders
    for store, _ in trials:  # each trial starts on a lock left by a dead process
        Path(f"{store}.lock").write_text(f"{socket.gethostname()} 999999999")
    barrier, results = ctx.Barrier(4, timeout=20), ctx.Queue()
    procs = [ctx.Process(target=_contend, args=(rank, trials, barrier, results)) for rank in range(4)]
    for proc in procs:  # how long the race takes: benchmarks/bench_timings.py
        proc.start()
    outcomes = [results.get(timeout=30) for _ in range(sum(n for _, n in trials))]
    for proc in procs:
        proc.join(timeout=30)
        assert proc.exitcode == 0
    for store, contenders in trials:
        mine = [o for s, _, o in outcomes if s == store]
        assert len(mine) == contenders and mine.count("won") == 1, (store, mine)
        assert all(o.startswith(f"{store}: in use by another sweep") for o in mine if o != "won")
        assert not Path(f"{store}.lock").exists()  # the winner's exit removed it


@pytest.mark.reliability
def test_a_store_from_another_layout_is_refused_untouched(tmp_path):
    grid = grid_for(tmp_path)
    store = tmp_path / "old.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    zarr.open_group(store, mode="r+").__delitem__("trim_hash")
    before = sorted((p.relative_to(store), p.stat().st_mtime_ns) for p in store.rglob("*"))
    with pytest.raises(SpecError, match="another version.*trim_hash"):
        prepare(store, grid, {})
    assert sorted((p.relative_to(store), p.stat().st_mtime_ns) for p in store.rglob("*")) == before
    not_a_store = tmp_path / "plain"
    not_a_store.mkdir()
    with pytest.raises(SpecError, match="not a sweep store"):
        prepare(not_a_store, grid, {})


def fresh_store(tmp_path, name="t.zarr"):
    grid = grid_for(tmp_path)
    store = tmp_path / name
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    return grid, store


def snapshot(store):
    return sorted((str(p.relative_to(store)), p.stat().st_mtime_ns, p.stat().st_size) for p in store.rglob("*"))


class RunsCode:
    """Unpickling this runs a shell command: what a crafted journal of the old (pickle) format could hold."""

    def __init__(self, command: str):
        self.command = command

    def __reduce__(self):
        return os.system, (self.command,)


@pytest.mark.reliability
def test_a_hostile_pickle_journal_of_an_earlier_version_is_never_run(tmp_path, caplog):
    _, store = fresh_store(tmp_path)
    marker = tmp_path / "pwned"
    record = pickle.dumps(((0, 0, 0, 0, 0, 0), RunsCode(f"touch {marker}")))
    assert b"system" in record  # the payload is real: pickle.loads of it would run the command
    legacy = store / StoreWriter.LEGACY_JOURNAL
    legacy.write_bytes(len(record).to_bytes(8, "little") + record)  # exactly the old journal's framing
    prepare(store, grid_for(tmp_path), {})  # the checks before a sweep read no pickle either
    with caplog.at_level(logging.WARNING, logger="pipeline.store.writer"):
        writer = StoreWriter(store)
    assert not marker.exists()
    assert writer.replayed == 0 and read_state(store).status.max() == 0
    assert any(str(legacy) in r.getMessage() and "not read" in r.getMessage() for r in caplog.records)
    writer.write_point(PointOutput((1, 0, 0, 0, 0, 1), 5, PointResult(status="verified", h0_ft=50.0), None, "w"))
    writer.close()  # the store still works
    assert read_state(store).status[1, 0, 0, 0, 0, 1] == CODE["verified"] and not marker.exists()
    assert legacy.read_bytes().endswith(record)  # left as it was: nothing is lost

    # The same pickle where the new journal belongs is refused as not a record; still nothing runs.
    (store / StoreWriter.JOURNAL).write_bytes(len(record).to_bytes(8, "little") + record)
    with pytest.raises(SpecError, match="_journal.bin: record 1 is not a result of this store"):
        StoreWriter(store)
    assert not marker.exists()


def _record(writer, index=(0, 1, 0, 0, 0, 2)) -> bytes:
    """A real journal record of the writer's store."""
    values = writer.point_values(PointOutput(index, 11, PointResult(status="verified", h0_ft=60.0), None, "w"))
    return encode_record(index, values, writer._layout)


def _valid_record(store):
    """A real journal record of this store, and the header and payload it is made of."""
    writer = StoreWriter(store)
    record = _record(writer)
    writer.close()
    n_header = struct.unpack_from("<4sIQ", record)[1]
    return record, json.loads(record[16:16 + n_header]), record[16 + n_header:-4]


def _frame(header: dict, payload: bytes, magic: bytes = b"HVJ1") -> bytes:
    head = json.dumps(header).encode()
    body = head + payload
    return struct.pack("<4sIQ", magic, len(head), len(payload)) + body + struct.pack("<I", zlib.crc32(body))


def _tamper(kind: str, header: dict, payload: bytes) -> bytes:
    h = json.loads(json.dumps(header))
    names = [v[0] for v in h["variables"]]
    if kind == "unknown name":
        h["variables"][0][0] = "__import__('os').system"
    elif kind == "missing name":
        h["variables"][-1][0] = h["variables"][0][0]
    elif kind == "wrong shape":
        i = names.index("t_s")
        h["variables"][i][2] = [h["variables"][i][2][0] - 1]
        h["variables"][-1][2] = [h["variables"][-1][2][0] + 1]  # the same total bytes
    elif kind == "non-numeric dtype":
        h["variables"][names.index("h0_ft")][1] = "|O"
    elif kind == "index off the grid":
        h["index"][-1] = 99
    elif kind == "index not integers":
        h["index"][0] = "0"
    elif kind == "status not a flag":
        i = names.index("status")
        offset = sum(np.prod(v[2], dtype=int) * np.dtype(v[1]).itemsize for v in h["variables"][:i])
        payload = payload[:offset] + b"\x7f" + payload[offset + 1:]
    elif kind == "header not JSON":
        return _frame({}, payload)[:16] + b"\x80" * 8 + payload
    elif kind == "extra key":
        h["code"] = "os.system('touch x')"
    elif kind == "bad checksum":
        good = _frame(h, payload)
        return good[:-4] + bytes(4 * [good[-1] ^ 0xFF])
    elif kind == "no magic":
        return _frame(h, payload, magic=b"\x80\x04\x95\x00")
    return _frame(h, payload)


TAMPERED = ["unknown name", "missing name", "wrong shape", "non-numeric dtype", "index off the grid",
            "index not integers", "status not a flag", "header not JSON", "extra key", "bad checksum", "no magic"]


@pytest.mark.reliability
@pytest.mark.parametrize("kind", TAMPERED)
def test_a_malformed_journal_is_refused_whole_naming_the_file_and_the_store_is_untouched(tmp_path, kind):
    grid, store = fresh_store(tmp_path)
    record, header, payload = _valid_record(store)
    bad = _tamper(kind, header, payload)
    if kind == "header not JSON":  # its lengths must still frame it, or it would read as cut short
        bad = struct.pack("<4sIQ", b"HVJ1", 8, len(payload)) + bad[16:] + struct.pack("<I", zlib.crc32(bad[16:]))
    journal = store / StoreWriter.JOURNAL
    journal.write_bytes(record + bad + record)
    before = snapshot(store)
    with pytest.raises(SpecError) as err:
        StoreWriter(store)
    message = str(err.value)
    assert message.startswith(f"{journal}: record 2 is not a result of this store") and "\n" not in message
    with pytest.raises(SpecError, match="record 2"):
        prepare(store, grid, {})  # refused before a sweep starts its cluster, too
    assert snapshot(store) == before and read_state(store).status.max() == 0  # not even record 1 was applied


@pytest.mark.reliability
def test_cli_refuses_a_malformed_journal_in_one_line_with_exit_2(tmp_path, capsys):
    _, store = fresh_store(tmp_path)
    _, header, payload = _valid_record(store)
    (store / StoreWriter.JOURNAL).write_bytes(_tamper("wrong shape", header, payload))
    code, out, err = run_main(["sweep", tmp_path / "s.yaml", "--store", store, "--dry-run"], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and f"{store / StoreWriter.JOURNAL}: record 1" in err


@pytest.mark.reliability
def test_a_record_cut_short_is_dropped_and_later_results_win(tmp_path):
    _, store = fresh_store(tmp_path)
    writer = StoreWriter(store, flush_interval_s=1e9)
    point = (1, 1, 0, 0, 0, 0)
    writer.write_point(PointOutput(point, 1, PointResult(status="iteration_limit"), None, "w"))
    writer.write_point(PointOutput((0, 0, 0, 0, 0, 1), 2, PointResult(status="infeasible"), None, "w"))
    writer.write_point(PointOutput(point, 3, PointResult(status="verified", h0_ft=77.0), None, "w"))
    record = _record(writer)
    for cut in (len(record) - 1, len(record) // 2, 20):  # a crash at any point of the write
        writer._journal.write(record[:cut])
        writer._journal.flush()
        assert len(read_journal(store / StoreWriter.JOURNAL, writer._layout)) == 3
        writer._journal.truncate(writer._journal.tell() - cut)
        writer._journal.seek(0, os.SEEK_END)
    writer._journal.write(record[:len(record) // 2])
    writer._journal.flush()
    assert read_state(store).status.max() == 0  # the 'crash': nothing reached the arrays
    again = StoreWriter(store)
    assert again.replayed == 3
    state = read_state(store)
    assert state.status[point] == CODE["verified"] and state.point_hash[point] == 3  # the later result won
    assert state.status[0, 0, 0, 0, 0, 1] == CODE["infeasible"] and state.status[0, 1, 0, 0, 0, 2] == 0
    again.close()
    assert xr.open_zarr(store).h0_ft.values[point] == 77.0


def test_a_journal_record_round_trips_exactly(tmp_path):
    """How long an append takes (well under a millisecond): benchmarks/bench_timings.py."""
    _, store = fresh_store(tmp_path)
    writer = StoreWriter(store, flush_interval_s=1e9)
    n_w, n_g = writer._arrays["warm_w"].shape[-1], writer._arrays["warm_lam_g"].shape[-1]
    structure = Structure(nodes=41, grading=1.6)
    assert writer.n_node >= 41 and n_w >= nlp_dimensions(structure)[1]  # sized for the sweep's finest mesh
    rng = np.random.default_rng(0)
    w = rng.normal(size=n_w)
    w[3] = np.nan
    warm = WarmStart(structure, w, rng.normal(size=n_w), rng.normal(size=n_g))
    result = PointResult(status="unverified", h0_ft=71.5, V0_kn=np.nan, iterations=17, warm=warm,
                         ipopt_status="Solve_Succeeded", mesh={"nodes": 41, "delay_nodes": 0, "grading": 1.6})
    for k in range(200):
        out = PointOutput((k % 2, k % 2, 0, 0, 0, k % 3), k + 1, result, None, "w")
        writer.write_point(out)
    (index, values), = read_journal(store / StoreWriter.JOURNAL, writer._layout)[-1:]
    expected = writer.point_values(out)
    assert index == out.index and set(values) == set(expected)
    for name, value in expected.items():
        if name != "finished_unix_s":
            assert np.array_equal(values[name], np.asarray(value), equal_nan=True), name
    writer.close()


@pytest.mark.reliability
def test_a_full_disk_during_a_flush_loses_no_result_and_the_next_writer_finishes(tmp_path, monkeypatch):
    """ENOSPC while the pending results move into the arrays: they stay pending and journalled, closing the
    writer keeps the journal, and the next writer replays every one of them (issue 22, item 5)."""
    import errno

    import pipeline.store.writer as writer_module

    _, store = fresh_store(tmp_path)
    writer = StoreWriter(store, flush_interval_s=1e9)
    points = [(1, 1, 0, 0, 0, 2), (0, 1, 0, 0, 0, 0), (0, 0, 0, 0, 0, 1)]
    for k, p in enumerate(points):
        writer.write_point(PointOutput(p, 10 + k, PointResult(status="verified", h0_ft=70.0 + k, rho=1.0 + k),
                                       None, "w"))
    real = writer_module._write_block
    calls = []

    def full(arr, *args):  # a few chunks are written, then the disk is full
        calls.append(arr)
        if len(calls) > 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(arr, *args)

    monkeypatch.setattr(writer_module, "_write_block", full)
    with pytest.raises(OSError):
        writer.flush()
    assert len(writer._pending) == 3  # nothing given up
    with pytest.raises(OSError):
        writer.close()
    journal = store / StoreWriter.JOURNAL
    assert len(read_journal(journal, writer._layout)) == 3  # the journal stays, every result in it
    monkeypatch.setattr(writer_module, "_write_block", real)  # space again
    again = StoreWriter(store)
    assert again.replayed == 3
    again.close()
    state, ds = read_state(store), xr.open_zarr(store)
    for k, p in enumerate(points):
        assert state.status[p] == CODE["verified"] and state.point_hash[p] == 10 + k
        assert ds.h0_ft.values[p] == 70.0 + k and ds.rho.values[p] == 1.0 + k
    assert not journal.exists()


@pytest.mark.reliability
def test_a_corrupted_length_field_before_the_last_record_refuses_the_journal(tmp_path):
    """Only a crash's last record may end early: a header length in record 3 of 9 that reaches past the records
    after it is damage, refused whole, not 7 results dropped as 'cut short' (issue 22, item 5)."""
    _, store = fresh_store(tmp_path)
    writer = StoreWriter(store, flush_interval_s=1e9)
    for k in range(9):
        writer.write_point(PointOutput((k % 2, k % 2, 0, 0, 0, k % 3), k + 1, PointResult(status="infeasible"),
                                       None, "w"))
    writer._journal.close()
    journal = store / StoreWriter.JOURNAL
    data = bytearray(journal.read_bytes())
    size = len(data) // 9
    struct.pack_into("<I", data, 2 * size + 4, struct.unpack_from("<I", data, 2 * size + 4)[0] + 20 * size)
    journal.write_bytes(bytes(data))
    with pytest.raises(SpecError, match="record 3 is not a result of this store .its length field reaches past"):
        read_journal(journal, writer._layout)


def test_a_chain_marked_swept_back_stays_marked_when_its_points_were_still_pending(tmp_path):
    """mark_swept_back wrote 1 into the array and the next flush of the chain's pending results wrote their 0
    over it: idle runs ended with 1 of 9 points flagged (issue 22, item 2)."""
    _, store = fresh_store(tmp_path)
    writer = StoreWriter(store, flush_interval_s=1e9)
    points = [(0, 0, 0, 0, 0, k) for k in range(3)]
    for k, p in enumerate(points):
        writer.write_point(PointOutput(p, k + 1, PointResult(status="verified", h0_ft=50.0), None, "w"))
    writer.mark_swept_back(points)
    writer.write_point(PointOutput((1, 1, 0, 0, 0, 0), 9, PointResult(status="infeasible"), None, "w"))
    writer.close()
    flags = xr.open_zarr(store).swept_back.values
    assert all(flags[p] == 1 for p in points) and flags[1, 1, 0, 0, 0, 0] == 0


def _plant(store, kind: str) -> str:
    """Something a sweep never writes, planted in a store; returns its path relative to the store."""
    chunk = next(p for p in sorted((store / "finished_unix_s").rglob("*")) if p.is_file() and p.name != "zarr.json")
    if kind == "fifo journal":
        os.mkfifo(store / StoreWriter.JOURNAL)
        return StoreWriter.JOURNAL
    if kind == "link loop":
        (store / "loop").symlink_to(store / "loop")
        return "loop"
    if kind == "link to /":
        (store / "h0_ft" / "root").symlink_to("/")
        return "h0_ft/root"
    if kind == "chunk to /dev/zero":
        chunk.unlink()
        chunk.symlink_to("/dev/zero")
        return str(chunk.relative_to(store))
    raise ValueError(kind)


@pytest.mark.reliability
@pytest.mark.parametrize("kind", ["fifo journal", "link loop", "link to /", "chunk to /dev/zero"])
def test_a_store_holding_what_a_sweep_never_writes_is_refused_and_verified_without_hanging(tmp_path, kind):
    """A FIFO, a link loop, a link to / or a chunk linked to /dev/zero made hv verify and the sweep's pre-run
    check hang or read until memory ran out (issue 22, item 3): now each is named, nothing in the store read."""
    from pipeline.store.compat import check_compatible
    from pipeline.verify import verify

    grid, store = fresh_store(tmp_path)
    writer = StoreWriter(store)
    writer.write_point(PointOutput((0, 0, 0, 0, 0, 0), 7, PointResult(status="infeasible"), None, "w"))
    writer.close()  # a chunk on disk
    planted = _plant(store, kind)
    with pytest.raises(SpecError) as err:
        check_compatible(store, grid, chunks=True)
    assert planted in str(err.value) and "\n" not in str(err.value)
    report = verify(store)
    assert not report.clean and any(f.where == planted and f.kind == "fault" for f in report.findings)
    assert "everything else" in report.skipped
