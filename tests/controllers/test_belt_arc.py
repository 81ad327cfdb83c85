import math

import pytest

from ssmr_mj.controllers.belt_arc import BeltArc, BeltArcGains
from ssmr_mj.robot.params import RobotParams

T_S = 0.01

PAPER_LOOP = {"k_r_nmsprad": 4.6, "c_th_1ps": 5.0, "slip_filter_s": 0.0}
"""The belt loop before the fidelity change (the paper's K2 as k_r): the rates quoted below."""


def lifted_wheel(k_span, encoder, *, duration_s=3.0, dt=2e-5, omega_ref=5.0, gains=PAPER_LOOP):
    """A lifted wheel (F_x = 0) behind the two-mass belt of docs/model.md (M4), under the belt ARC.

    Returns the peak |thetadot_wheel - omega_ref| over the last second, rad/s (inf: diverged).
    """
    rb = RobotParams(belt_span_stiffness_npm=k_span)
    j1, j2 = rb.pulley_side_inertia_kgm2, rb.wheel_side_inertia_kgm2
    r1, r2 = rb.driving_pulley_radius_m, rb.driven_pulley_radius_m
    kb, cb = rb.belt_stiffness_npm, rb.belt_damping_nspm
    ctl = BeltArc(BeltArcGains(encoder=encoder, **gains), rb, T_S)
    tg = wg = tw = ww = 0.0
    n_sub = round(T_S / dt)
    peak = 0.0
    slip = rb.wheel_radius_m * omega_ref  # v_x = 0: thetadot_d = s_x* / r = omega_ref
    for step in range(round(duration_s / T_S)):
        if encoder == "motor":  # motor encoder / k = gearbox output / k_t
            ang, spd = tg / rb.belt_ratio, wg / rb.belt_ratio
        else:
            ang, spd = tw, ww
        tau = ctl.step([0.0] * 4, [slip] * 4, 0.0, 0.0, [ang] * 4, [spd] * 4)[0]
        for _ in range(n_sub):
            tension = kb * (r1 * tg - r2 * tw) + cb * (r1 * wg - r2 * ww)
            loss = rb.drive_damping_nms * ww + rb.shaft_friction_nm * 2 / math.pi * math.atan(
                ww / 0.05
            )
            wg += dt * (rb.gearbox_ratio * tau - r1 * tension) / j1
            ww += dt * (r2 * tension - loss) / j2
            tg += dt * wg
            tw += dt * ww
        if not math.isfinite(ww):
            return math.inf
        if step * T_S > duration_s - 1.0:
            peak = max(peak, abs(ww - omega_ref))
    return peak


@pytest.mark.parametrize("k_span", [1e4, 1e5, 1e6])
def test_motor_encoder_loop_is_stable_with_every_belt(k_span):
    # collocated feedback: the belt mode cannot destabilise it
    assert lifted_wheel(k_span, "motor") < 0.05


@pytest.mark.parametrize("k_span", [1e4, 1e5, 1e6])
def test_default_soft_loop_is_stable_with_every_belt(k_span):
    # the default k_r = 0.5, c_th = 1 loop converges more slowly (c_th = 1/s) but as surely
    assert lifted_wheel(k_span, "motor", duration_s=8.0, gains={}) < 0.01


def test_wheel_encoder_loop_excites_a_soft_belt():
    # docs/model.md §7: across a compliant belt a 100 Hz loop on the wheel encoder rings (6.7
    # and 21 Hz modes at 1e4 and 1e5 N/m per span) and is fine at 1e6 N/m (67 Hz)
    assert lifted_wheel(1e4, "wheel") > 1.0
    assert lifted_wheel(1e5, "wheel") > 1.0
    assert lifted_wheel(1e6, "wheel") < 0.05


def rigid_wheel_run(force_n, slip_mps, *, wheel_force, duration_s=2.0, dt=5e-4, **gains):
    """Rigid belt wheel J_eq thetaddot = k tau - r F_x - c thetadot - A_f S - D under the ARC."""
    rb = RobotParams()
    ctl = BeltArc(BeltArcGains(**{**PAPER_LOOP, **gains}), rb, T_S)
    th = w = 0.0
    hist = []
    for _ in range(round(duration_s / T_S)):
        tau = ctl.step([force_n] * 4, [slip_mps] * 4, 0.0, 0.0, [th] * 4, [w] * 4)[0]
        for _ in range(round(T_S / dt)):
            loss = rb.drive_damping_nms * w + rb.shaft_friction_nm * 2 / math.pi * math.atan(
                w / 0.05
            )
            acc = rb.drive_ratio * tau - rb.wheel_radius_m * wheel_force(w) - loss
            w += dt * acc / rb.reflected_inertia_kgm2
            th += dt * w
        hist.append((w, ctl.reference_speed_radps[0], ctl.sliding_radps[0], tau))
    return hist


def test_tracks_the_reference_speed_with_the_true_drive_model():
    # exact model and F_x = F_x*: J_eq sdot = -k_r s, rate k_r / J_eq = 27 1/s; 2 s is 55 of them
    hist = rigid_wheel_run(4.0, 0.3, wheel_force=lambda w: 4.0, gamma=(0.0,) * 4)
    w, wd, s, _ = hist[-1]
    assert wd == pytest.approx(0.3 / 0.15)
    assert w == pytest.approx(2.0, abs=1e-4)
    assert abs(s) < 1e-5
    # adapting c_eq and D (collinear regressors at constant speed) adds a slow mode, still
    # converging (measured: |s| 0.022 -> 0.013 -> 0.005 rad/s at 1, 2, 4 s)
    hist = rigid_wheel_run(4.0, 0.3, wheel_force=lambda w: 4.0)
    assert abs(hist[-1][0] - 2.0) < 3e-3
    assert abs(hist[-1][2]) < 0.8 * abs(hist[len(hist) // 2][2])


def test_a_lifted_wheel_is_speed_limited_not_spun_up():
    # F_x* = 0 but the ground gives nothing: the wheel holds thetadot_d (s_x* = 0 -> 0 rad/s)
    hist = rigid_wheel_run(0.0, 0.0, wheel_force=lambda w: 0.0)
    assert max(abs(h[0]) for h in hist) < 0.05
    # whereas the open-loop feedforward r F_x* of a 10 N demand would spin it up
    hist = rigid_wheel_run(10.0, 0.0, wheel_force=lambda w: 0.0)
    assert abs(hist[-1][0]) < 0.5


def test_torque_is_saturated_and_reported():
    rb = RobotParams()
    ctl = BeltArc(BeltArcGains(), rb, T_S)
    tau = ctl.step([500.0] * 4, [0.0] * 4, 0.0, 0.0, [0.0] * 4, [0.0] * 4)
    assert tau == [rb.motor_torque_limit_nm] * 4
    assert ctl.saturated == [True] * 4


def test_the_command_acceleration_feeds_forward_from_the_first_step():
    # thetaddot_d = (vdot_x + sigma_i (b/2) omegadot) / r already at step 1 (it was 0 there,
    # a start kick of J_eq thetaddot_d / k one step later); "measured" still starts at 0
    rb = RobotParams()
    ctl = BeltArc(BeltArcGains(), rb, T_S)
    ctl.step([0.0] * 4, [0.0] * 4, 0.5, 0.0, [0.0] * 4, [20.0] * 4, (0.4, 2.0))
    for i, sigma in enumerate((-1.0, 1.0, -1.0, 1.0)):
        want = (0.4 + sigma * rb.track_m / 2 * 2.0) / rb.wheel_radius_m
        assert ctl.reference_accel_radps2[i] == pytest.approx(want, rel=1e-12)
    measured = BeltArc(BeltArcGains(accel_reference="measured"), rb, T_S)
    measured.step([0.0] * 4, [0.0] * 4, 0.5, 0.0, [0.0] * 4, [20.0] * 4, (0.4, 2.0))
    assert measured.reference_accel_radps2 == [0.0] * 4
