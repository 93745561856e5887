//! Scenario tests through the library API: each feature of the thesis's controller and each of
//! our fixes, driven by motion commands as a remote would send them.

// Legs are indices into several per-leg arrays at once.
#![allow(clippy::needless_range_loop)]

mod common;

use hexapod_gait::motion::stance_update;
use hexapod_gait::{Gait, GaitConfig};
use hexapod_types::{
    FootTargets, GaitMode, ImuSample, LEGS, MotionCommand, RobotDescription, feet_flags,
    imu_status, motion_flags, phase,
};

fn gait() -> Gait {
    let Ok(g) = Gait::new(&RobotDescription::phantomx(), GaitConfig::default()) else {
        panic!("the built-in description gives a gait");
    };
    g
}

fn walk(v: [f64; 2], w: f64) -> MotionCommand {
    MotionCommand {
        velocity_m_s: v,
        yaw_rate_rad_s: w,
        ..MotionCommand::default()
    }
}

fn swinging(out: &FootTargets) -> usize {
    out.phase.iter().filter(|p| **p == phase::SWING).count()
}

fn max_dist_to_default(g: &Gait) -> f64 {
    (0..LEGS)
        .map(|l| {
            let p = g.feet()[l];
            let d = g.default_stance()[l];
            (p[0] - d[0]).hypot(p[1] - d[1])
        })
        .fold(0.0, f64::max)
}

#[test]
fn starts_standing_at_the_default_stance_and_stays_there() {
    let desc = RobotDescription::phantomx();
    let mut g = gait();
    for _ in 0..100 {
        let out = g.step(&MotionCommand::default(), None);
        assert_eq!(swinging(&out), 0);
        assert_eq!(out.legs_allowed_in_air, 1, "Table 4.1: still -> 1");
        assert_eq!(out.mode, GaitMode::Combined as u8);
        assert_eq!(out.flags, 0);
        for leg in 0..LEGS {
            // the table at 0.09 m: 0.176 m straight out along the mount yaw
            let (m, yaw) = desc.mount(leg);
            let p = out.feet_m[leg];
            assert!((p[0] - (m[0] + 0.176 * yaw.cos())).abs() < 1e-12);
            assert!((p[1] - (m[1] + 0.176 * yaw.sin())).abs() < 1e-12);
            assert!((p[2] + 0.09).abs() < 1e-12);
        }
    }
    assert_eq!(g.stats().lifts, 0);
}

#[test]
fn height_follows_the_command_at_the_description_rate_within_the_table() {
    let mut g = gait();
    let up = MotionCommand {
        height_rate_m_s: 1.0, // asks for far more than the robot's rate
        ..MotionCommand::default()
    };
    let mut last = g.height_m();
    for _ in 0..25 {
        let out = g.step(&up, None);
        // 20 mm/s at 50 Hz: 0.4 mm per period
        assert!((out.body_height_m - last - 0.0004).abs() < 1e-12);
        last = out.body_height_m;
    }
    assert!((g.height_m() - 0.10).abs() < 1e-9);
    for _ in 0..500 {
        g.step(&up, None);
    }
    assert!(
        (g.height_m() - 0.12).abs() < 1e-12,
        "clamped to the table's top"
    );
    // stance radius followed the table (0.145 m at 0.12 m) once the legs re-stepped
    for _ in 0..300 {
        g.step(&MotionCommand::default(), None);
    }
    assert!(max_dist_to_default(&g) < GaitConfig::default().min_step_m);
    let desc = RobotDescription::phantomx();
    let (r, _) = g
        .workspace()
        .frame(1)
        .polar([g.feet()[1][0], g.feet()[1][1]]);
    assert!((r - desc.stance_at(1, 0.12).0).abs() < 0.008, "{r}");
}

#[test]
fn stance_feet_move_by_eq_3_1_while_walking_and_turning() {
    let mut g = gait();
    let cmd = walk([0.05, 0.02], 0.2);
    let mut prev = g.step(&cmd, None);
    let mut checked = 0;
    for _ in 0..300 {
        let out = g.step(&cmd, None);
        for leg in 0..LEGS {
            if prev.phase[leg] == phase::STANCE && out.phase[leg] == phase::STANCE {
                let p = prev.feet_m[leg];
                let e = stance_update(
                    [p[0], p[1]],
                    out.body_velocity_m_s,
                    out.body_yaw_rate_rad_s,
                    0.02,
                );
                assert!((e[0] - out.feet_m[leg][0]).abs() < 1e-12);
                assert!((e[1] - out.feet_m[leg][1]).abs() < 1e-12);
                checked += 1;
            }
        }
        prev = out;
    }
    assert!(checked > 1000);
    // the body went at the commanded velocity for at least part of the time
    assert!((prev.body_velocity_m_s[0] - 0.05).abs() < 0.03, "{prev:?}");
}

#[test]
fn walking_straight_keeps_the_commanded_speed_with_a_tripod_gait() {
    let mut g = gait();
    let cmd = walk([0.1, 0.0], 0.0);
    let mut speed = 0.0;
    let mut in_air_max = 0;
    let mut halted = 0;
    for k in 0..1000 {
        let out = g.step(&cmd, None);
        if k >= 200 {
            speed += out.body_velocity_m_s[0];
            in_air_max = in_air_max.max(swinging(&out));
            if out.flags & feet_flags::HALTED != 0 {
                halted += 1;
            }
            assert_eq!(out.legs_allowed_in_air, 3, "Table 4.1: > 40 mm/s -> 3");
        }
    }
    let mean = speed / 800.0;
    assert!(mean > 0.095, "mean speed {mean}");
    assert_eq!(halted, 0);
    assert!(
        g.stats().moved_path_m > 0.97 * g.stats().wanted_path_m,
        "{:?}",
        g.stats()
    );
    assert_eq!(in_air_max, 3, "a tripod swings");
    assert!(g.stats().lifts > 60);
}

#[test]
fn released_sticks_return_the_legs_one_at_a_time_furthest_first() {
    let mut g = gait();
    for _ in 0..170 {
        g.step(&walk([0.1, 0.05], 0.3), None);
    }
    // wait for the body to stop (deceleration) and the walking swings to land
    let mut out = g.step(&MotionCommand::default(), None);
    while out.body_velocity_m_s != [0.0, 0.0] || out.body_yaw_rate_rad_s != 0.0 {
        out = g.step(&MotionCommand::default(), None);
    }
    while swinging(&out) > 1 {
        out = g.step(&MotionCommand::default(), None);
    }
    let mut returned = Vec::new();
    for _ in 0..2000 {
        let before = *g.feet();
        let defaults = *g.default_stance();
        let was = g.in_air();
        let out = g.step(&MotionCommand::default(), None);
        assert!(swinging(&out) <= 1, "one at a time");
        for leg in 0..LEGS {
            if out.phase[leg] == phase::SWING && !was[leg] {
                // the leg that lifts is the furthest from its default stance
                let d =
                    |l: usize| (before[l][0] - defaults[l][0]).hypot(before[l][1] - defaults[l][1]);
                for other in 0..LEGS {
                    assert!(
                        d(leg) + 1e-9 >= d(other),
                        "lifted {leg}, but {other} was further"
                    );
                }
                returned.push(leg);
            }
        }
    }
    assert!(!returned.is_empty());
    assert!(max_dist_to_default(&g) < GaitConfig::default().min_step_m);
}

#[test]
fn stop_flag_stops_and_returns_to_stance() {
    let mut g = gait();
    for _ in 0..100 {
        g.step(&walk([0.1, 0.0], 0.0), None);
    }
    let stop = MotionCommand {
        velocity_m_s: [0.1, 0.0],
        flags: motion_flags::STOP,
        ..MotionCommand::default()
    };
    let mut out = g.step(&stop, None);
    assert_ne!(out.flags & feet_flags::STOPPED, 0);
    for _ in 0..1000 {
        out = g.step(&stop, None);
    }
    assert_eq!(out.body_velocity_m_s, [0.0, 0.0]);
    assert!(max_dist_to_default(&g) < GaitConfig::default().min_step_m);
}

#[test]
fn commands_are_limited_to_what_the_legs_can_follow() {
    let cfg = GaitConfig::default();
    let mut g = gait();
    // acceleration: one period of a full stick adds max_accel * dt
    let out = g.step(&walk([1.0, 0.0], 0.0), None);
    assert!((out.body_velocity_m_s[0] - cfg.max_accel_m_s2 / 50.0).abs() < 1e-12);
    assert_ne!(out.flags & feet_flags::COMMAND_LIMITED, 0);
    // speed cap, and the rotation limit while walking and turning
    for _ in 0..400 {
        g.step(&walk([1.0, 0.0], 5.0), None);
    }
    let out = g.step(&walk([1.0, 0.0], 5.0), None);
    let speed = out.body_velocity_m_s[0].hypot(out.body_velocity_m_s[1]);
    assert!(speed <= cfg.max_speed_m_s + 1e-12);
    let frac = speed / cfg.max_speed_m_s + out.body_yaw_rate_rad_s.abs() / cfg.max_yaw_rate_rad_s;
    assert!(frac <= cfg.walk_turn_limit + 1e-9, "{frac}");
    assert!(out.body_yaw_rate_rad_s < 0.5 * cfg.max_yaw_rate_rad_s);
    // turning alone may use more of the yaw range
    let mut g = gait();
    let mut fastest: f64 = 0.0;
    for _ in 0..400 {
        let out = g.step(&walk([0.0, 0.0], 5.0), None);
        assert!(out.body_yaw_rate_rad_s <= cfg.max_yaw_rate_rad_s + 1e-12);
        fastest = fastest.max(out.body_yaw_rate_rad_s);
    }
    assert!(fastest > 0.4, "{fastest}");
}

#[test]
fn a_full_reversal_ramps_through_zero() {
    let cfg = GaitConfig::default();
    let mut g = gait();
    for _ in 0..200 {
        g.step(&walk([0.1, 0.0], 0.0), None);
    }
    let mut prev = g.step(&walk([0.1, 0.0], 0.0), None).body_velocity_m_s[0];
    let mut lowest: f64 = 1.0;
    for _ in 0..150 {
        let out = g.step(&walk([-0.1, 0.0], 0.0), None);
        let v = out.body_velocity_m_s[0];
        // the ramp never jumps; only the workspace guard may brake harder (towards zero)
        if out.flags & (feet_flags::SLOWED | feet_flags::HALTED) == 0 {
            assert!(
                (prev - v).abs() <= cfg.max_accel_m_s2 / 50.0 + 1e-12,
                "{prev} -> {v}"
            );
        } else {
            assert!(v.abs() <= prev.abs() + cfg.max_accel_m_s2 / 50.0 + 1e-12);
        }
        prev = v;
        lowest = lowest.min(v);
    }
    assert!(lowest < -0.05, "{lowest}");
}

#[test]
fn modes_come_from_the_command_zero_keeps_and_unknown_is_counted() {
    let mut g = gait();
    let m = |mode: u8| MotionCommand {
        mode,
        ..MotionCommand::default()
    };
    assert_eq!(g.step(&m(1), None).mode, 1);
    assert_eq!(g.step(&m(0), None).mode, 1);
    assert_eq!(g.step(&m(2), None).mode, 2);
    assert_eq!(g.step(&m(99), None).mode, 2);
    assert_eq!(g.step(&m(4), None).mode, 2);
    assert_eq!(g.stats().unknown_modes, 2);
    assert_eq!(g.step(&m(6), None).mode, 6);
    assert_eq!(g.step(&m(7), None).mode, 7);
    assert_eq!(g.mode(), GaitMode::BalanceWalk);
}

#[test]
fn non_finite_commands_stop_the_robot_and_are_counted() {
    let mut g = gait();
    for _ in 0..100 {
        g.step(&walk([0.1, 0.0], 0.0), None);
    }
    let bad = MotionCommand {
        velocity_m_s: [f64::NAN, 0.1],
        yaw_rate_rad_s: f64::INFINITY,
        ..MotionCommand::default()
    };
    let mut out = g.step(&bad, None);
    for _ in 0..200 {
        out = g.step(&bad, None);
        assert!(out.feet_m.iter().flatten().all(|v| v.is_finite()));
    }
    assert_eq!(out.body_velocity_m_s, [0.0, 0.0]);
    assert_eq!(g.stats().bad_commands, 201);
}

/// A floor tilted by `floor` under an ideal body: the IMU reads the floor minus the estimate.
fn imu(floor: [f64; 2], out: &FootTargets) -> ImuSample {
    common::imu_for(floor, out)
}

#[test]
fn balance_stand_levels_the_body_by_eq_2_9_in_half_a_second() {
    // The ideal body here follows the estimate at once, so the model of the servos' lag is off
    // (with it, see `the_lag_model_removes_the_overshoot_of_a_lagging_body`).
    let Ok(mut g) = Gait::new(
        &RobotDescription::phantomx(),
        GaitConfig {
            balance_lag_s: 0.0,
            ..GaitConfig::default()
        },
    ) else {
        panic!("gait");
    };
    let floor = [0.08, -0.04];
    let cmd = MotionCommand {
        mode: GaitMode::BalanceStand as u8,
        velocity_m_s: [0.1, 0.0], // sticks are ignored in mode 6
        ..MotionCommand::default()
    };
    let mut out = g.step(&cmd, None);
    let mut settled = None;
    for k in 0..100 {
        let s = imu(floor, &out);
        let tilt = s.rpy_rad[0].abs().max(s.rpy_rad[1].abs());
        if settled.is_none() && tilt < 0.05 * 0.08 {
            settled = Some(k);
        }
        out = g.step(&cmd, Some(&s));
        assert_eq!(out.body_velocity_m_s, [0.0, 0.0]);
    }
    let k = settled.expect("levels");
    assert!(k <= 25, "settled after {k} periods (thesis: about 0.5 s)");
    let est = out.floor_roll_pitch_rad;
    assert!(
        (est[0] - floor[0]).abs() < 1e-3 && (est[1] - floor[1]).abs() < 1e-3,
        "{est:?}"
    );
    // eq. 2.9: each stance foot stands on the estimated plane
    for leg in 0..LEGS {
        let p = out.feet_m[leg];
        let dz = p[1] * est[0].tan() - p[0] * est[1].tan();
        assert!((p[2] - (-out.body_height_m + dz)).abs() < 1e-9);
    }
    // a left foot is higher than the right on a floor rolled left side up
    assert!(out.feet_m[1][2] > out.feet_m[4][2] + 0.02);
}

#[test]
fn a_floor_steeper_than_the_legs_reach_is_followed_as_far_as_they_reach() {
    let desc = RobotDescription::phantomx();
    let mut g = gait();
    let mut checker = common::Checker::new(&desc, 50.0);
    let floor = [0.3, 0.0];
    let cmd = MotionCommand {
        mode: GaitMode::BalanceStand as u8,
        ..MotionCommand::default()
    };
    let mut out = g.step(&cmd, None);
    for _ in 0..300 {
        out = g.step(&cmd, Some(&imu(floor, &out)));
        checker.check(&out);
    }
    assert_eq!(checker.v.total(), 0, "{:?}", checker.v);
    let est = out.floor_roll_pitch_rad[0];
    // more than the 10 degrees the balancing must take, less than the floor
    assert!(est > 0.18 && est < 0.3, "{est}");
    // as far as they reach: a little more slope would put a standing foot (or a default stance
    // point a swing would land on) outside the workspace
    let ws = g.workspace();
    let steeper = (est + 0.005).tan();
    let outside = (0..LEGS).any(|leg| {
        let p = out.feet_m[leg];
        let d = g.default_stance()[leg];
        let z = |y: f64| -out.body_height_m + y * steeper;
        !ws.contains(leg, [p[0], p[1], z(p[1])]) || !ws.contains(leg, [d[0], d[1], z(d[1])])
    });
    assert!(outside, "the estimate stopped at {est} with room left");
}

#[test]
fn balance_stand_uses_the_whole_workspace_depth_for_a_10_degree_floor() {
    let desc = RobotDescription::phantomx();
    let mut g = gait();
    let mut checker = common::Checker::new(&desc, 50.0);
    let floor = [10f64.to_radians(), 0.0];
    let cmd = MotionCommand {
        mode: GaitMode::BalanceStand as u8,
        ..MotionCommand::default()
    };
    let mut out = g.step(&cmd, None);
    for _ in 0..100 {
        out = g.step(&cmd, Some(&imu(floor, &out)));
        checker.check(&out);
    }
    assert_eq!(checker.v.total(), 0, "{:?}", checker.v);
    let tilt = floor[0] - out.floor_roll_pitch_rad[0];
    assert!(tilt.abs() < 1e-3, "body still rolled by {tilt}");
    // the uphill middle foot stands above the stance region (30 mm + the 30 mm lift below the
    // coxa axis), which could not take the 97 mm between the middle feet
    let (lo, _) = g.workspace().stance_depth_range();
    assert!(-out.feet_m[1][2] < lo - 0.01, "{:?}", out.feet_m[1]);
    assert!(out.feet_m[1][2] - out.feet_m[4][2] > 0.095);
    // no steps were needed: the feet stood still while the body levelled
    assert_eq!(g.stats().lifts, 0);
}

#[test]
fn a_foot_standing_high_steps_with_a_lower_swing() {
    // Balancing on a 10 degree floor, then lowering the body: the stance table moves the
    // default stance outwards and the legs step there, the uphill ones from near the top of
    // the workspace, where a 30 mm swing would leave it.
    let desc = RobotDescription::phantomx();
    let mut g = gait();
    let mut checker = common::Checker::new(&desc, 50.0);
    let floor = [10f64.to_radians(), 0.0];
    let mut cmd = MotionCommand {
        mode: GaitMode::BalanceStand as u8,
        ..MotionCommand::default()
    };
    let mut out = g.step(&cmd, None);
    for _ in 0..100 {
        out = g.step(&cmd, Some(&imu(floor, &out)));
    }
    cmd.mode = 0;
    cmd.height_rate_m_s = -0.02;
    let mut start_z = [0.0; LEGS];
    let mut rise = [0.0f64; LEGS];
    let mut low_swings = 0;
    let mut prev = out;
    for k in 0..600 {
        if k == 100 {
            cmd.height_rate_m_s = 0.0;
        }
        out = g.step(&cmd, Some(&imu(floor, &out)));
        checker.check(&out);
        for leg in 0..LEGS {
            let up = out.phase[leg] == phase::SWING;
            if up && prev.phase[leg] != phase::SWING {
                start_z[leg] = prev.feet_m[leg][2];
                rise[leg] = 0.0;
            }
            if up {
                rise[leg] = rise[leg].max(out.feet_m[leg][2] - start_z[leg]);
            }
            if !up && prev.phase[leg] == phase::SWING && rise[leg] < 0.029 {
                low_swings += 1;
                // (measured in the body frame, which sinks meanwhile)
                assert!(rise[leg] >= 0.005, "leg {leg} rose only {}", rise[leg]);
            }
        }
        prev = out;
    }
    assert_eq!(checker.v.total(), 0, "{:?}", checker.v);
    assert!(g.stats().lifts >= 6, "{}", g.stats().lifts);
    assert!(low_swings >= 1, "no swing was lowered");
    assert_eq!(g.stats().workspace_corrections, 0);
    // and the body is level again, standing at the new default stance
    let tilt = floor[0] - out.floor_roll_pitch_rad[0];
    assert!(tilt.abs() < 1e-3, "{tilt}");
    assert!(max_dist_to_default(&g) < GaitConfig::default().min_step_m);
}

#[test]
fn the_lag_model_removes_the_overshoot_of_a_lagging_body() {
    // A body that takes up the estimate with the servos' lag (first order, 60 ms), read by the
    // IMU a period later and used the period after (as in the closed loop with the sim-plant):
    // plain eq. 2.9 overshoots; with the model of that lag it does not, and it still levels
    // within the thesis's half second.
    let step = 10f64.to_radians();
    let run = |lag_s: f64| {
        let cfg = GaitConfig {
            balance_lag_s: lag_s,
            ..GaitConfig::default()
        };
        let Ok(mut g) = Gait::new(&RobotDescription::phantomx(), cfg) else {
            panic!("gait");
        };
        let cmd = MotionCommand {
            mode: GaitMode::BalanceStand as u8,
            ..MotionCommand::default()
        };
        let follow = 1.0 - (-0.02f64 / 0.06).exp();
        let mut body_est = 0.0;
        let mut readings = [step, step];
        let mut level_at = None;
        let mut overshoot: f64 = 0.0;
        for k in 0..100 {
            let s = ImuSample {
                rpy_rad: [readings[0], 0.0, 0.0],
                ..ImuSample::default()
            };
            let out = g.step(&cmd, Some(&s));
            body_est += follow * (out.floor_roll_pitch_rad[0] - body_est);
            let reading = step - body_est;
            readings = [readings[1], reading];
            if level_at.is_none() && reading.abs() < 0.05 * step {
                level_at = Some(k);
            }
            overshoot = overshoot.max(-reading);
        }
        (level_at.unwrap_or(1000), overshoot / step)
    };
    let (_, plain) = run(0.0);
    let (k, modelled) = run(0.08);
    assert!(plain > 0.05, "eq. 2.9 alone overshot by {plain}");
    assert!(modelled < 0.01, "with the lag model: {modelled}");
    assert!(k <= 26, "levelled after {k} periods");
}

#[test]
fn unusable_imu_samples_are_skipped() {
    let mut g = gait();
    let cmd = MotionCommand {
        mode: GaitMode::BalanceStand as u8,
        ..MotionCommand::default()
    };
    let s = ImuSample {
        rpy_rad: [0.2, 0.0, 0.0],
        status: imu_status::CALIBRATING,
        ..ImuSample::default()
    };
    let nan = ImuSample {
        rpy_rad: [f64::NAN, 0.0, 0.0],
        ..ImuSample::default()
    };
    for _ in 0..20 {
        g.step(&cmd, Some(&s));
        g.step(&cmd, Some(&nan));
    }
    assert_eq!(g.floor_roll_pitch_rad(), [0.0, 0.0]);
    assert_eq!(g.stats().imu_ignored, 40);
}

#[test]
fn balance_walk_walks_on_the_estimated_slope() {
    let mut g = gait();
    let floor = [0.0, 0.08];
    let cmd = MotionCommand {
        mode: GaitMode::BalanceWalk as u8,
        velocity_m_s: [0.06, 0.0],
        ..MotionCommand::default()
    };
    let mut out = g.step(&cmd, None);
    for _ in 0..600 {
        let s = imu(floor, &out);
        out = g.step(&cmd, Some(&s));
    }
    let est = out.floor_roll_pitch_rad;
    assert!((est[1] - floor[1]).abs() < 0.01, "{est:?}");
    assert!(out.body_velocity_m_s[0] > 0.05);
    for leg in 0..LEGS {
        if out.phase[leg] == phase::STANCE {
            let p = out.feet_m[leg];
            let dz = p[1] * est[0].tan() - p[0] * est[1].tan();
            assert!((p[2] - (-out.body_height_m + dz)).abs() < 1e-9);
        }
    }
    // leaving the balancing modes lets the estimate relax back to level
    let combined = MotionCommand {
        mode: GaitMode::Combined as u8,
        ..MotionCommand::default()
    };
    g.step(&combined, None);
    for _ in 0..200 {
        out = g.step(&MotionCommand::default(), None);
    }
    assert_eq!(out.floor_roll_pitch_rad, [0.0, 0.0]);
}

#[test]
fn a_leg_that_cannot_lift_slows_or_halts_the_body_instead_of_leaving() {
    // Swings last 3 s: the legs in the air block their neighbours, which reach their boundary.
    let cfg = GaitConfig {
        lift_duration_s: 3.0,
        ..GaitConfig::default()
    };
    let desc = RobotDescription::phantomx();
    for mode in [
        GaitMode::TimeToBoundary,
        GaitMode::Combined,
        GaitMode::FurthestBehind,
    ] {
        let mut g = Gait::new(&desc, cfg.clone()).expect("gait");
        let mut checker = common::Checker::new(&desc, cfg.rate_hz);
        let cmd = MotionCommand {
            velocity_m_s: [0.12, 0.0],
            mode: mode as u8,
            ..MotionCommand::default()
        };
        let (mut slowed, mut halted) = (0, 0);
        for _ in 0..1500 {
            let out = g.step(&cmd, None);
            checker.check(&out);
            slowed += u32::from(out.flags & feet_flags::SLOWED != 0);
            halted += u32::from(out.flags & feet_flags::HALTED != 0);
        }
        assert!(
            slowed + halted > 100,
            "{mode:?}: slowed {slowed} halted {halted}"
        );
        assert_eq!(checker.v.total(), 0, "{mode:?}: {:?}", checker.v);
    }
}

#[test]
fn mode_2_lifts_a_leg_only_when_it_nears_its_boundary() {
    let desc = RobotDescription::phantomx();
    let mut g = Gait::new(&desc, GaitConfig::default()).expect("gait");
    let cmd = MotionCommand {
        velocity_m_s: [0.03, 0.0],
        mode: GaitMode::TimeToBoundary as u8,
        ..MotionCommand::default()
    };
    let mut first_lift = None;
    for k in 0..400 {
        let out = g.step(&cmd, None);
        if first_lift.is_none() && swinging(&out) > 0 {
            first_lift = Some(k);
        }
    }
    // at 30 mm/s the first foot needs well over a second to come within 0.4 s of its boundary
    let k = first_lift.expect("lifts eventually");
    assert!(k > 40, "first lift after {k} periods");
    // mode 1 starts stepping at once
    let mut g = Gait::new(&desc, GaitConfig::default()).expect("gait");
    let cmd = MotionCommand {
        mode: GaitMode::FurthestBehind as u8,
        ..cmd
    };
    let mut first = None;
    for k in 0..100 {
        if first.is_none() && swinging(&g.step(&cmd, None)) > 0 {
            first = Some(k);
        }
    }
    assert!(first.expect("mode 1 lifts") < 10);
}

#[test]
fn mode_1_lifts_the_leg_furthest_behind_first() {
    // Put the legs at different distances behind their default by walking, then reverse: the
    // first leg mode 1 lifts is the one with the largest eq. 4.2 distance.
    let desc = RobotDescription::phantomx();
    let cfg = GaitConfig::default();
    let mut g = Gait::new(&desc, cfg.clone()).expect("gait");
    let cmd = MotionCommand {
        velocity_m_s: [0.004, 0.0], // quota 1: one leg at a time
        mode: GaitMode::FurthestBehind as u8,
        ..MotionCommand::default()
    };
    let mut checked = 0;
    for _ in 0..3000 {
        let before = *g.feet();
        let defaults = *g.default_stance();
        let was = g.in_air();
        let out = g.step(&cmd, None);
        for leg in 0..LEGS {
            if out.phase[leg] == phase::SWING && !was[leg] {
                let v = out.body_velocity_m_s;
                let dist = |l: usize| {
                    hexapod_gait::motion::queue_distance(
                        [before[l][0], before[l][1]],
                        defaults[l],
                        v,
                        0.0,
                        3.0,
                        1.0,
                    )
                };
                for other in 0..LEGS {
                    if !was[other] && other != leg {
                        // positions moved by one stance step since the choice: allow for it
                        assert!(
                            dist(leg) + 1e-3 >= dist(other),
                            "lifted {leg} before {other}"
                        );
                    }
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 3, "{checked}");
}

#[test]
fn bad_configs_and_descriptions_are_refused_with_their_name() {
    let desc = RobotDescription::phantomx();
    let e = Gait::new(&desc, GaitConfig::at_rate(5.0)).unwrap_err();
    assert!(e.to_string().contains("rate_hz"), "{e}");
    // a stance table outside the workspace
    let text = hexapod_types::robot::PHANTOMX_MK2_TOML
        .replace("[0.090, 0.176, 0.0]", "[0.090, 0.230, 0.0]");
    let bad = RobotDescription::from_toml_str(&text).expect("still a valid description");
    let e = Gait::new(&bad, GaitConfig::default()).unwrap_err();
    assert!(e.to_string().contains("default stance of leg"), "{e}");
}

#[test]
fn steady_walks_in_every_direction_keep_the_limited_speed() {
    let desc = RobotDescription::phantomx();
    let cases: [([f64; 2], f64); 7] = [
        ([0.1, 0.0], 0.0),
        ([-0.1, 0.0], 0.0),
        ([0.0, 0.1], 0.0),
        ([0.07, 0.07], 0.0),
        ([0.0, 0.0], 0.5),
        ([0.1, 0.0], 0.3),
        ([0.15, 0.0], 0.0),
    ];
    for (v, w) in cases {
        let mut g = Gait::new(&desc, GaitConfig::default()).expect("gait");
        let mut checker = common::Checker::new(&desc, 50.0);
        for _ in 0..200 {
            checker.check(&g.step(&walk(v, w), None));
        }
        let before = *g.stats();
        let mut halted = 0;
        for _ in 0..800 {
            let out = g.step(&walk(v, w), None);
            checker.check(&out);
            halted += u32::from(out.flags & feet_flags::HALTED != 0);
        }
        let st = g.stats();
        let kept = (st.moved_path_m - before.moved_path_m + st.moved_turn_rad
            - before.moved_turn_rad)
            / (st.wanted_path_m - before.wanted_path_m + st.wanted_turn_rad
                - before.wanted_turn_rad);
        assert!(kept > 0.98, "{v:?} {w}: kept {kept}");
        assert_eq!(halted, 0, "{v:?} {w}");
        assert_eq!(checker.v.total(), 0, "{v:?} {w}: {:?}", checker.v);
    }
}

#[test]
fn sit_stops_and_lowers_the_body_to_the_bottom_of_the_table() {
    let mut g = gait();
    let sit = MotionCommand {
        velocity_m_s: [0.1, 0.0],
        flags: motion_flags::SIT,
        ..MotionCommand::default()
    };
    let mut out = g.step(&sit, None);
    assert_ne!(out.flags & feet_flags::STOPPED, 0);
    for _ in 0..200 {
        out = g.step(&sit, None);
    }
    assert_eq!(out.body_velocity_m_s, [0.0, 0.0]);
    assert!(
        (out.body_height_m - 0.06).abs() < 1e-9,
        "{}",
        out.body_height_m
    );
}

#[test]
fn mode_2_lifts_the_leg_closest_in_time_to_its_boundary_first() {
    let desc = RobotDescription::phantomx();
    let mut g = Gait::new(&desc, GaitConfig::default()).expect("gait");
    let cmd = MotionCommand {
        velocity_m_s: [0.03, 0.05],
        yaw_rate_rad_s: 0.1,
        mode: GaitMode::TimeToBoundary as u8,
        ..MotionCommand::default()
    };
    // time until a stance foot leaves the region it may stand in, by eq. 3.1 in 5 ms steps
    let time_to_exit = |g: &Gait, leg: usize, v: [f64; 2], w: f64| {
        let p = g.feet()[leg];
        let mut xy = [p[0], p[1]];
        for k in 0..1000 {
            xy = stance_update(xy, v, w, 0.005);
            if !g.workspace().stance_contains(leg, [xy[0], xy[1], p[2]]) {
                return f64::from(k) * 0.005;
            }
        }
        5.0
    };
    let mut checked = 0;
    let mut prev_v = ([0.0; 2], 0.0);
    for _ in 0..1500 {
        let was = g.in_air();
        let t: Vec<f64> = (0..LEGS)
            .map(|l| time_to_exit(&g, l, prev_v.0, prev_v.1))
            .collect();
        let out = g.step(&cmd, None);
        let lifted: Vec<usize> = (0..LEGS)
            .filter(|l| out.phase[*l] == phase::SWING && !was[*l])
            .collect();
        if !lifted.is_empty() && !was.iter().any(|a| *a) && prev_v.0[0] > 0.0 {
            // nothing was in the air, so nothing blocked the most urgent leg: it must be lifted
            let urgent = (0..LEGS)
                .min_by(|a, b| t[*a].total_cmp(&t[*b]))
                .expect("six legs");
            let t_lifted = lifted.iter().map(|l| t[*l]).fold(f64::INFINITY, f64::min);
            assert!(
                t_lifted <= t[urgent] + 0.03,
                "lifted {lifted:?} ({t_lifted}), {urgent} had {}",
                t[urgent]
            );
            checked += 1;
        }
        prev_v = (out.body_velocity_m_s, out.body_yaw_rate_rad_s);
    }
    assert!(checked >= 1, "{checked}");
}

#[test]
fn balancing_raises_the_body_to_give_the_legs_room_for_a_steeper_floor() {
    // BalanceWalk keeps every foot standing, and every default stance, where it can lift by
    // 15 mm (`GaitConfig::balance_walk_rise_m`), which at the default 90 mm height leaves 45 mm
    // up and 60 mm down: a 10 degree roll (97 mm between the middle feet) needs a higher body.
    let desc = RobotDescription::phantomx();
    let mut g = gait();
    let mut checker = common::Checker::new(&desc, 50.0);
    let floor = [10f64.to_radians(), 0.0];
    let cmd = MotionCommand {
        mode: GaitMode::BalanceWalk as u8,
        ..MotionCommand::default()
    };
    let mut out = g.step(&cmd, None);
    for _ in 0..600 {
        out = g.step(&cmd, Some(&imu(floor, &out)));
        checker.check(&out);
    }
    assert_eq!(checker.v.total(), 0, "{:?}", checker.v);
    assert!(out.body_height_m > 0.095, "raised to {}", out.body_height_m);
    let tilt = floor[0] - out.floor_roll_pitch_rad[0];
    assert!(tilt.abs() < 0.005, "body still rolled by {tilt}");
}

#[test]
fn balancing_in_place_lowers_the_body_when_the_downhill_feet_reach_out_too_far() {
    // On a 10 degree floor the downhill middle foot stands 139 mm deep at the default height,
    // within 5 mm of where its radius leaves the workspace: the body sinks a little.
    let mut g = gait();
    let floor = [-10f64.to_radians(), 0.0];
    let cmd = MotionCommand {
        mode: GaitMode::BalanceStand as u8,
        ..MotionCommand::default()
    };
    let mut out = g.step(&cmd, None);
    for _ in 0..150 {
        out = g.step(&cmd, Some(&imu(floor, &out)));
    }
    let h0 = RobotDescription::phantomx().stance.default_height_m;
    assert!(out.body_height_m < h0 - 0.002, "{}", out.body_height_m);
    assert!(out.body_height_m > h0 - 0.01, "{}", out.body_height_m);
    let tilt = floor[0] - out.floor_roll_pitch_rad[0];
    assert!(tilt.abs() < 1e-3, "{tilt}");
}

#[test]
fn leaving_a_10_degree_balance_for_walking_brings_the_feet_back_where_they_can_lift() {
    // Mode 6 on a 10 degree floor stands the uphill feet above the stance region; switching to
    // a walking mode lets the estimate relax (Combined) or shrink to what walking allows
    // (BalanceWalk) without a target leaving the workspace, and the robot walks.
    let desc = RobotDescription::phantomx();
    for mode in [GaitMode::Combined, GaitMode::BalanceWalk] {
        let mut g = gait();
        let mut checker = common::Checker::new(&desc, 50.0);
        let floor = [10f64.to_radians(), 0.0];
        let stand = MotionCommand {
            mode: GaitMode::BalanceStand as u8,
            ..MotionCommand::default()
        };
        let mut out = g.step(&stand, None);
        for _ in 0..100 {
            out = g.step(&stand, Some(&imu(floor, &out)));
            checker.check(&out);
        }
        let (lo, _) = g.workspace().stance_depth_range();
        assert!(out.feet_m.iter().any(|p| -p[2] < lo - 0.01));
        let walk = MotionCommand {
            mode: mode as u8,
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        };
        for _ in 0..500 {
            out = g.step(&walk, Some(&imu(floor, &out)));
            checker.check(&out);
        }
        assert_eq!(checker.v.total(), 0, "{mode:?}: {:?}", checker.v);
        assert_eq!(g.stats().workspace_corrections, 0);
        assert!(g.stats().lifts > 10, "{mode:?}: {} lifts", g.stats().lifts);
        assert!(
            out.body_velocity_m_s[0] > 0.045,
            "{mode:?}: {:?}",
            out.body_velocity_m_s
        );
        // every standing foot is where it can lift again: by the full height walking, by what
        // BalanceWalk keeps while balancing
        let rise = match mode {
            GaitMode::BalanceWalk => GaitConfig::default().balance_walk_rise_m,
            _ => g.workspace().lift_m(),
        };
        for leg in 0..LEGS {
            if out.phase[leg] == phase::STANCE {
                assert!(
                    g.workspace().stands(leg, out.feet_m[leg], rise),
                    "{mode:?} {leg}"
                );
            }
        }
        let est = out.floor_roll_pitch_rad[0];
        match mode {
            GaitMode::Combined => assert_eq!(est, 0.0),
            _ => assert!(est > 0.1 && est < floor[0], "{est}"),
        }
    }
}
