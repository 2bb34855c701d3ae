"""Derived groups (`boundary`, `band`) answer only while their values are those they were written with
(issue 22, item 4): an edited or damaged group is a finding of hv verify, and hv inside computes the boundary
from the rays instead of trusting it."""

from __future__ import annotations

import warnings

import zarr

from pipeline.analysis.boundary import analyze
from pipeline.analysis.derived import (
    GROUP,
    boundary_for,
    is_current,
    open_boundary,
    open_store,
    write_boundary,
)
from pipeline.analysis.membership import inside
from pipeline.store.synthetic import ellipse, synthetic_store
from pipeline.verify import verify


def _store(tmp_path):
    ds = synthetic_store(lambda at: ellipse(30.0, 100.0, 80.0), {}, [-80.0, -40.0, 0.0, 40.0, 80.0], 60.0)
    path = tmp_path / "s.zarr"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds.to_zarr(path, zarr_format=3, consolidated=True)
    write_boundary(path, analyze(open_store(path)))
    return path


def test_a_scaled_boundary_curve_is_not_trusted(tmp_path):
    path = _store(tmp_path)
    assert is_current(open_boundary(path), open_store(path))
    assert boundary_for(path)[1] == "boundary group"
    before = inside(path, 14000.0, 20.0, 60.0)
    _scale_curve(path)  # the edit of issue 22: 'outside' for a point the rays put inside
    assert not is_current(open_boundary(path), open_store(path))
    assert boundary_for(path)[1] == "computed"
    after = inside(path, 14000.0, 20.0, 60.0)
    assert after.inside == before.inside and after.source != before.source


def test_verify_finds_an_edited_boundary_group_of_a_real_store(store_copy):
    _, path = store_copy
    write_boundary(path, analyze(open_store(path)))
    assert not [f for f in verify(path).findings if f.check == GROUP]
    _scale_curve(path)
    findings = [f for f in verify(path).findings if f.check == GROUP]
    assert len(findings) == 1 and findings[0].kind == "fault" and "content_sha256" in findings[0].message


def _scale_curve(path) -> None:
    curve = zarr.open_group(path, mode="r+")[f"{GROUP}/curve_V_kn"]
    curve[...] = curve[...] * 0.1


def test_a_garbled_source_runs_attribute_is_not_current_and_no_traceback(tmp_path):
    path = _store(tmp_path)
    group = zarr.open_group(path, mode="r+")[GROUP]
    group.attrs["source_runs"] = "abc"
    zarr.consolidate_metadata(path)
    assert not is_current(open_boundary(path), open_store(path))
    assert inside(path, 14000.0, 20.0, 60.0).source != "boundary group"


def test_a_garbled_boundary_metadata_file_is_one_finding_and_the_next_sweep_drops_the_group(store_copy, capsys):
    """The review: a garbled boundary/zarr.json crashed hv verify with a traceback and made hv sweep refuse the
    whole store over a group it can recompute."""
    from pipeline.cli.main import main

    spec, path = store_copy
    write_boundary(path, analyze(open_store(path)))
    (path / GROUP / "zarr.json").write_text("{garbled")
    findings = verify(path).findings
    assert [(f.check, f.kind, f.where) for f in findings] == [("metadata", "fault", f"{GROUP}/zarr.json")]
    assert main(["sweep", str(spec), "--store", str(path), "--workers", "1"]) == 0
    assert not (path / GROUP).exists() and verify(path).clean


def _log_a_run(path, run_id: str) -> None:
    """What a rerun that solves nothing leaves: one more entry in the run log, the same arrays."""
    import json

    root = zarr.open_group(path, mode="r+")
    runs = json.loads(root.attrs.get("runs", "[]"))
    root.attrs["runs"] = json.dumps(runs + [{"id": run_id, "computed": 0}])
    zarr.consolidate_metadata(path)


def test_a_rerun_that_changed_no_point_refreshes_the_group_instead_of_rewriting_it(tmp_path):
    from pipeline.analysis.derived import refresh_boundary

    path = _store(tmp_path)
    _log_a_run(path, "r1")
    assert not is_current(open_boundary(path), open_store(path))  # stale by the run log alone
    chunks = {p: p.stat().st_mtime_ns for p in (path / GROUP).rglob("c/*")}
    assert chunks
    assert refresh_boundary(path, analyze(open_store(path)))
    assert is_current(open_boundary(path), open_store(path))
    assert {p: p.stat().st_mtime_ns for p in (path / GROUP).rglob("c/*")} == chunks  # no value written
    assert boundary_for(path)[1] == "boundary group"

    # Other values (a point moved): not refreshed; the caller writes the group.
    moved = analyze(open_store(path))
    moved["curve_h_ft"] = moved["curve_h_ft"] + 1.0
    assert not refresh_boundary(path, moved)
    assert is_current(open_boundary(path), open_store(path))  # and the group left as it was
