"""The tyre-model check: its weight, its prediction, and what it does on both plants."""

import functools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssmr_mj.controllers.model_trust import ModelTrustSettings, TyreModelTrust
from ssmr_mj.controllers.tyre import normalized_force
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import CHI
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

TS = 0.01


def _trust(settings=None):
    return TyreModelTrust(settings or ModelTrustSettings(), 18.0, 0.2, 90.0, TS)


def _feed(trust, error_scale, seconds=5.0):
    """Feeds a lateral speed sin(2t); the prediction is the true vdot_y times error_scale."""
    n = round(seconds / TS)
    for k in range(n + 1):
        t = k * TS
        v_y = 0.1 * math.sin(2 * t)
        # the prediction for the coming period: the mean slope over it, off by error_scale
        true = 0.1 * (math.sin(2 * (t + TS)) - math.sin(2 * t)) / TS
        trust.update(v_y, true * error_scale)
    return trust.weight


def test_it_starts_untrusted_and_trusts_an_exact_model():
    trust = _trust()
    assert trust.weight == 0.0 and trust.ratio == 2.0
    assert _feed(trust, 1.0, 0.2) == 0.0  # the start value decays over the 1 s window
    assert _feed(trust, 1.0) == 1.0
    assert trust.ratio < 0.3  # what is left of the start value (R 2 -> ~0.2 in 5 s)


def test_it_distrusts_a_wrong_model_and_a_model_wrong_by_half():
    # residual = (1 - scale) measured: R = |1 - scale|
    assert _feed(_trust(), -1.0) == 0.0  # the wrong sign: R = 2
    half = _trust()
    _feed(half, 0.25, 15.0)  # R = 0.75 -> w = 0.5
    assert half.ratio == pytest.approx(0.75, abs=0.03)
    assert half.weight == pytest.approx(0.5, abs=0.06)


def test_disabled_it_stays_at_zero():
    assert _feed(_trust(ModelTrustSettings(enabled=False)), 1.0) == 0.0


def test_bad_settings_are_one_line_errors():
    with pytest.raises(ConfigError, match="trust_ratio < distrust_ratio"):
        ModelTrustSettings(trust_ratio=1.0, distrust_ratio=0.5)
    with pytest.raises(ConfigError, match="window_s"):
        ModelTrustSettings(window_s=0.0)


def test_the_prediction_is_the_tyre_models_lateral_acceleration():
    trust = _trust()
    loads = [40.0, 45.0, 50.0, 42.0]
    slips = [0.05, -0.02, 0.1, 0.0]
    v_x, v_y, omega, mu = 0.8, 0.03, 0.5, 0.6
    total = 0.0
    for i, chi in enumerate((1.0, 1.0, -1.0, -1.0)):
        s_y = -(v_y + chi * 0.2 * omega)
        total += normalized_force(slips[i], s_y, 90.0)[1] * mu * loads[i]
    got = trust.predicted_lateral_accel(slips, v_y, v_x, omega, mu, loads)
    assert got == pytest.approx(total / 18.0 - omega * v_x, rel=1e-12)
    # sliding to the left (v_y > 0) the tyres push right: the force term is negative
    assert trust.predicted_lateral_accel([0.0] * 4, 0.05, 0.0, 0.0, mu, loads) < -1.0


_speed = st.floats(-3.0, 3.0)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
    _speed,
    _speed,
    _speed,
    st.lists(st.floats(0.0, 200.0), min_size=4, max_size=4),
)
def test_the_inlined_prediction_is_normalized_force_bit_for_bit(slips, v_y, v_x, omega, loads):
    # predicted_lateral_accel inlines the tyre model (one call a period): the same numbers
    trust, mu = _trust(), 0.6
    total = 0.0
    for i in range(4):
        s_y = -(v_y + CHI[i] * 0.2 * omega)
        total += normalized_force(slips[i], s_y, 90.0)[1] * mu * loads[i]
    expected = total / 18.0 - omega * v_x
    got = trust.predicted_lateral_accel(slips, v_y, v_x, omega, mu, loads)
    assert math.copysign(1.0, got) == math.copysign(1.0, expected) and got == expected


@functools.cache
def _s(plant, *sets):
    scenario = load_scenario("s-flat", [f"plant={plant}", "duration_s=8", *sets])
    outcome = run_scenario(scenario, record_internals=True)
    assert outcome.status == "completed", outcome.reason
    return outcome.result


def test_on_the_reference_plant_it_trusts_the_model_and_tracks_far_better():
    # measured 8 s: trust 1 from 1.8 s on; e_pos 6.6e-4 -> 5.4e-5 (full S e_y 5.3e-4 -> 3.3e-5)
    on, off = (
        _s("reference"),
        _s("reference", "controller.gains.fidelity.model_trust.enabled=false"),
    )
    w = on.series["internals.model_trust"]
    assert w[:100].max() < 1.0 and w[300:].min() == 1.0
    assert on.metrics["e_y_rms"] < 0.2 * off.metrics["e_y_rms"]
    assert on.metrics["e_x_rms"] < 0.3 * off.metrics["e_x_rms"]


@pytest.mark.slow
def test_on_mujoco_it_never_trusts_the_model_so_nothing_changes():
    # measured: R never below 1.96 (median 4.6) on the S path
    on, off = _s("mujoco"), _s("mujoco", "controller.gains.fidelity.model_trust.enabled=false")
    assert on.series["internals.model_trust"].max() == 0.0
    assert on.series["internals.model_trust_ratio"].min() > 1.5
    assert on.metrics == off.metrics


@pytest.mark.parametrize(
    "part",
    ["trusted_lateral_slip=false", "lateral_feedforward=false", "trusted_slip_filter=false"],
)
def test_on_the_reference_plant_each_of_the_three_parts_helps(part):
    # measured 8 s, e_pos RMS, without the front/rear split (trusted_rear_weight 1): all three
    # 5.4e-5; without the lateral slips at omega_r 1.12e-4, without the lateral feed-forward
    # 2.26e-4, with the 50 ms slip filters kept 2.05e-4. With the split (the default) the
    # lateral slips no longer matter (4.85e-5 -> 5.0e-5; the other two 9.2e-5, 1.0e-4):
    # docs/results.md, the ablation
    no_split = "controller.gains.fidelity.trusted_rear_weight=1.0"
    full = _s("reference", no_split).metrics["e_pos_rms"]
    part_off = _s("reference", no_split, f"controller.gains.fidelity.{part}")
    assert part_off.metrics["e_pos_rms"] > 1.5 * full
