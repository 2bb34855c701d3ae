"""Vehicle configuration: loading, validation messages, overrides and the parameter vector."""

import math

import numpy as np
import pytest

from model.params import FLAT_SCHEMA, PARAM_INDEX, PARAM_NAMES, ConfigError, load_vehicle, parse_overrides


def test_default_config_is_complete_and_sourced(vehicle):
    assert set(vehicle.values) == set(FLAT_SCHEMA)
    assert all(vehicle.sources[name].strip() for name in FLAT_SCHEMA)


def test_vector_order_and_derived_arms(vehicle):
    p = vehicle.vector()
    assert p.shape == (len(PARAM_NAMES),)
    assert p[PARAM_INDEX["sigma"]] == pytest.approx(0.089)
    assert p[PARAM_INDEX["m_slug"]] == pytest.approx(13000 / 32.174)
    # Arms are station differences: pivot SL 300 behind a c.g. at SL 296 -> l_R = +4 in.
    d = vehicle.derived()
    assert d["l_R_ft"] == pytest.approx((vehicle["pivot_SL_in"] - vehicle["cg_SL_in"]) / 12)
    assert d["h_hs_ft"] == pytest.approx((103 - 81.65) / 12)


def test_moving_the_cg_moves_every_arm_together(vehicle):
    moved = vehicle.with_overrides({"cg_SL_in": vehicle["cg_SL_in"] + 12})
    for arm in ("l_R_ft", "l_w_ft", "l_f_ft", "l_hs_ft"):
        assert moved.derived()[arm] == pytest.approx(vehicle.derived()[arm] - 1.0)


@pytest.mark.reliability
@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda r: r["rotor"].update(sigmaa={"value": 1, "unit": "-", "source": "x"}), "rotor.sigmaa: unknown"),
        (lambda r: r["rotor"]["sigma"].update(value=1.2), "sigma: must be < 1"),
        (lambda r: r["mass"]["weight_lb"].update(value=-5.0), "weight_lb: must be > 0"),
        (lambda r: r["rotor"]["sigma"].update(value="big"), "rotor.sigma.value"),
        (lambda r: r["rotor"]["sigma"].update(value=float("nan")), "sigma: must be a finite number"),
        (lambda r: r["rotor"]["sigma"].pop("value"), "rotor.sigma.value"),
        (lambda r: r["rotor"].pop("K_ind"), "K_ind: missing required parameter"),
        (lambda r: r["rotor"]["R_ft"].update(unit="m"), "rotor.R_ft.unit: expected 'ft'"),
        (lambda r: r.update(engines={}), "engines: unknown section"),
        (lambda r: r["limits"]["theta_f_min_deg"].update(value=20.0), "theta_f_min_deg: must be below"),
    ],
)
def test_invalid_config_names_file_and_key(broken_config, edit, expected):
    path = broken_config(edit)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    message = str(info.value)
    assert str(path) in message and expected in message
    assert "\n" not in message


@pytest.mark.reliability
def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_vehicle(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_vehicle(bad)


def test_overrides(vehicle):
    over = vehicle.with_overrides(parse_overrides(["K_ind=1.2", "eta_p = 0.9"]))
    assert over["K_ind"] == 1.2 and over["eta_p"] == 0.9
    assert over.vector()[PARAM_INDEX["K_ind"]] == 1.2
    assert vehicle["K_ind"] == 1.15  # the original is untouched
    assert "override" in over.sources["K_ind"]


@pytest.mark.reliability
@pytest.mark.parametrize(
    "item, expected",
    [("K_indd=1", "unknown parameter 'K_indd'"), ("K_ind", "expected NAME=VALUE"), ("K_ind=abc", "not a number")],
)
def test_bad_overrides(item, expected):
    with pytest.raises(ConfigError, match=expected):
        parse_overrides([item])


@pytest.mark.reliability
def test_override_is_range_checked(vehicle):
    with pytest.raises(ConfigError, match="eta_p: must be <= 1"):
        vehicle.with_overrides({"eta_p": 1.5})
    with pytest.raises(ConfigError, match="weight_lb"):
        vehicle.with_weight(-1.0)
    assert math.isfinite(np.sum(vehicle.with_weight(15000).vector()))
