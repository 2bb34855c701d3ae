"""A parameter that the spec's axes set at every point cannot also be overridden (--set or the spec's
`overrides`): applied, the store would record a vehicle no point was solved with (issue 22, item 1)."""

from __future__ import annotations

import pytest
import yaml

from model.paths import CONFIG_DIR
from pipeline.cli.main import main

QUICK = CONFIG_DIR / "sweeps" / "quick.yaml"


@pytest.mark.parametrize(("setting", "axis"), [
    ("weight_lb=20000", "axes.weight_lb"),
    ("Omega_bar_min=0.5", "axes.omega_min"),
])
def test_set_of_an_axis_parameter_is_refused_and_nothing_is_created(tmp_path, capsys, setting, axis):
    store = tmp_path / "s.zarr"
    assert main(["sweep", str(QUICK), "--store", str(store), "--set", setting]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"--set {setting.split('=')[0]}" in err and axis in err
    assert not store.exists()


def test_spec_overrides_of_a_perturbed_parameter_are_refused(tmp_path, capsys):
    spec = yaml.safe_load(QUICK.read_text())
    spec |= {"vehicle": str(CONFIG_DIR / "xv15.yaml"), "overrides": {"K_ind": 1.2},
             "perturbations": {"K_ind": [1.1]}}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert main(["sweep", str(path), "--store", str(tmp_path / "p.zarr"), "--dry-run"]) == 2
    assert "overrides.K_ind: set at every point by the spec's perturbations.K_ind" in capsys.readouterr().err


def test_a_parameter_no_axis_sets_is_still_accepted(tmp_path, capsys):
    assert main(["sweep", str(QUICK), "--store", str(tmp_path / "s.zarr"), "--set", "K_ind=1.2", "--dry-run"]) == 0
    assert "would solve 9" in capsys.readouterr().out
