//! The plant's behaviour through its public step API: standing, tilting with the floor, lifting
//! legs, falling, walking, overload and reset.

use hexapod_sim_plant::{Plant, PlantConfig};
use hexapod_types::{
    BodyTruth, JointTargets, LEGS, RobotDescription, SimControl, servo_error, sim_command,
};

fn plant() -> (RobotDescription, Plant) {
    let d = RobotDescription::phantomx();
    let p = Plant::new(&d, PlantConfig::without_noise());
    (d, p)
}

fn stance_targets(p: &Plant) -> JointTargets {
    JointTargets {
        goal_ticks: p.stance_ticks(),
        ..JointTargets::default()
    }
}

/// Goal ticks that put `leg`'s foot at `foot` (body frame), through the stack's IK.
fn leg_ticks(d: &RobotDescription, leg: usize, foot: [f64; 3]) -> [u16; 3] {
    let mut ik = hexapod_ik::Ik::new(d, hexapod_ik::IkOptions::default());
    ik.solve_leg(leg, foot).ticks
}

fn default_foot(d: &RobotDescription, leg: usize) -> [f64; 3] {
    let h = d.stance.default_height_m;
    let (r, b) = d.stance_at(leg, h);
    let ([mx, my], yaw) = d.mount(leg);
    [mx + r * (yaw + b).cos(), my + r * (yaw + b).sin(), -h]
}

fn tilt_deg(t: &BodyTruth) -> (f64, f64) {
    (t.rpy_rad[0].to_degrees(), t.rpy_rad[1].to_degrees())
}

#[test]
fn standing_holds_its_pose() {
    let (d, mut p) = plant();
    let start = p.truth();
    assert_eq!(start.contact, [1; LEGS]);
    assert_eq!(start.fallen, 0);
    // standing height is the table's, less the servos' compliance under the weight (a few mm)
    let h = d.stance.default_height_m;
    assert!(
        start.position_m[2] < h && start.position_m[2] > h - 0.012,
        "{start:?}"
    );
    p.apply_joint_targets(&stance_targets(&p));
    p.step(2.0);
    let settled = p.truth();
    p.step(10.0);
    let later = p.truth();
    for i in 0..3 {
        assert!(
            (later.position_m[i] - settled.position_m[i]).abs() < 0.5e-3,
            "{settled:?} -> {later:?}"
        );
        assert!(
            (later.position_m[i] - start.position_m[i]).abs() < 2e-3,
            "{start:?} -> {later:?}"
        );
        assert!((later.rpy_rad[i]).abs() < 0.5f64.to_radians(), "{later:?}");
    }
    assert_eq!(later.contact, [1; LEGS]);
    assert_eq!(later.fallen, 0);
    assert!((later.sim_time_s - 12.0).abs() < 1e-9);
    // the feet did not move on the floor
    for leg in 0..LEGS {
        for i in 0..2 {
            assert!((later.feet_world_m[leg][i] - start.feet_world_m[leg][i]).abs() < 1e-3);
        }
        assert!(later.feet_world_m[leg][2].abs() < 1.5e-3);
    }
    // the servos hold their goals within their compliance and report no errors
    let s = p.servo_states();
    for i in 0..18 {
        let e = i32::from(s.present_ticks[i]) - i32::from(p.stance_ticks()[i]);
        assert!(e.abs() <= 12, "joint {i}: {e} ticks off");
        assert_eq!(s.error_bits[i], 0);
        assert_eq!(s.torque_enabled[i], 1);
    }
}

#[test]
fn a_floor_tilt_step_tilts_the_body_with_the_floor() {
    let (_d, mut p) = plant();
    p.apply_joint_targets(&stance_targets(&p));
    p.step(0.5);
    let roll = 8f64.to_radians();
    let pitch = -5f64.to_radians();
    p.control(&SimControl {
        command: sim_command::FLOOR_STEP,
        floor_rpy_rad: [roll, pitch, 0.0],
        ..SimControl::default()
    });
    p.step(0.02);
    let t = p.truth();
    let (r, pi) = tilt_deg(&t);
    assert!((r - 8.0).abs() < 0.5 && (pi + 5.0).abs() < 0.5, "{t:?}");
    assert_eq!(t.floor_rpy_rad, [roll, pitch, 0.0]);
    assert_eq!(t.contact, [1; LEGS]);
    assert_eq!(t.fallen, 0);
    // the IMU's accelerometer sees it too: gravity tilted in the sensor frame
    p.step(3.0);
    let imu = p.imu_raw();
    let [ax, ay, az] = imu.accel_m_s2;
    assert!((ay.atan2(az) - roll).abs() < 1f64.to_radians(), "{imu:?}");
    assert!(
        ((-ax).atan2(ay.hypot(az)) - pitch).abs() < 1f64.to_radians(),
        "{imu:?}"
    );
    // and a ramp back to level is followed smoothly
    p.control(&SimControl {
        command: sim_command::FLOOR_RAMP,
        floor_rpy_rad: [0.0; 3],
        duration_s: 1.0,
        ..SimControl::default()
    });
    p.step(0.5);
    let (r, _) = tilt_deg(&p.truth());
    assert!((r - 4.0).abs() < 0.6, "half-way through the ramp: {r}");
    p.step(0.6);
    let (r, pi) = tilt_deg(&p.truth());
    assert!(r.abs() < 0.5 && pi.abs() < 0.5);
}

#[test]
fn lifting_three_legs_that_are_not_neighbours_keeps_it_standing() {
    let (d, mut p) = plant();
    let mut t = stance_targets(&p);
    // LF, LR and RM up by 4 cm: the tripod RF, LM, RR carries the body
    for leg in [0, 2, 4] {
        let mut f = default_foot(&d, leg);
        f[2] += 0.04;
        t.goal_ticks[leg * 3..leg * 3 + 3].copy_from_slice(&leg_ticks(&d, leg, f));
    }
    let before = p.truth();
    p.apply_joint_targets(&t);
    p.step(2.0);
    let after = p.truth();
    assert_eq!(after.contact, [0, 1, 0, 1, 0, 1], "{after:?}");
    assert_eq!(after.fallen, 0);
    let (r, pi) = tilt_deg(&after);
    assert!(r.abs() < 3.0 && pi.abs() < 3.0, "{after:?}");
    assert!((after.position_m[2] - before.position_m[2]).abs() < 0.02);
    for leg in [0, 2, 4] {
        assert!(
            after.feet_world_m[leg][2] > 0.02,
            "leg {leg} is up: {after:?}"
        );
    }
}

#[test]
fn lifting_a_whole_side_makes_it_fall() {
    let (d, mut p) = plant();
    let mut t = stance_targets(&p);
    // the left legs fold up and in, as high as they go
    for leg in 0..3 {
        let f = default_foot(&d, leg);
        let ([mx, my], _) = d.mount(leg);
        let folded = [mx + (f[0] - mx) * 0.6, my + (f[1] - my) * 0.6, 0.06];
        t.goal_ticks[leg * 3..leg * 3 + 3].copy_from_slice(&leg_ticks(&d, leg, folded));
    }
    p.apply_joint_targets(&t);
    p.step(3.0);
    let after = p.truth();
    assert_eq!(after.fallen, 1, "{after:?}");
    let (r, _) = tilt_deg(&after);
    // rolled to the left (left side down is a negative roll) until the body's edge hit the floor
    assert!(r < -5.0, "tipped to the left: {after:?}");
    assert_eq!(&after.contact[..3], &[0, 0, 0][..]);
    assert!(after.position_m[2] < 0.06, "{after:?}");
}

#[test]
fn walking_moves_the_body_the_way_the_legs_push() {
    let (d, mut p) = plant();
    // a tripod gait written from scratch: each tripod pushes back 3 cm in stance, the other swings
    let tripods = [[0usize, 2, 4], [1, 3, 5]];
    let stride = 0.03;
    let half_period = 0.6;
    let steps = 40;
    let start = p.truth();
    for cycle in 0..6 {
        for (phase, stance_set) in tripods.iter().enumerate() {
            for k in 1..=steps {
                let s = f64::from(k) / f64::from(steps);
                let mut t = stance_targets(&p);
                for leg in 0..LEGS {
                    let f = default_foot(&d, leg);
                    let in_stance = stance_set.contains(&leg);
                    // stance: +stride/2 -> -stride/2 along x; swing: back to front, lifted
                    let x = if in_stance {
                        stride * (0.5 - s)
                    } else {
                        stride * (s - 0.5)
                    };
                    let z = if in_stance {
                        0.0
                    } else {
                        0.03 * (std::f64::consts::PI * s).sin()
                    };
                    let foot = [f[0] + x, f[1], f[2] + z];
                    t.goal_ticks[leg * 3..leg * 3 + 3].copy_from_slice(&leg_ticks(&d, leg, foot));
                }
                p.apply_joint_targets(&t);
                p.step(half_period / f64::from(steps));
                let _ = (cycle, phase);
            }
        }
    }
    let end = p.truth();
    let dx = end.position_m[0] - start.position_m[0];
    let dy = end.position_m[1] - start.position_m[1];
    assert_eq!(end.fallen, 0, "{end:?}");
    // 12 half cycles of up to 3 cm each; the servos lag so not all of it
    assert!(dx > 0.12 && dx < 0.4, "moved {dx} m forward: {end:?}");
    assert!(dy.abs() < 0.03, "sideways {dy}");
    assert!(end.rpy_rad[2].abs() < 5f64.to_radians());
}

#[test]
fn pushing_against_a_stop_overloads_and_the_servo_stays_limp_until_torque_is_enabled() {
    let (d, mut p) = plant();
    let mut t = stance_targets(&p);
    // LM coxa (index 3): a goal far beyond its stop
    let [_, hi] = d.tick_limits(1, 0);
    t.goal_ticks[3] = 1023;
    p.apply_joint_targets(&t);
    p.step(0.2);
    let s = p.servo_states();
    assert_eq!(
        s.error_bits[3], 0,
        "still moving or straining, not yet overloaded"
    );
    p.step(2.0);
    let s = p.servo_states();
    assert_eq!(s.present_ticks[3], hi, "at the stop");
    assert_eq!(
        s.error_bits[3] & servo_error::OVERLOAD,
        servo_error::OVERLOAD
    );
    assert_eq!(s.torque_enabled[3], 0);
    // limp: a reachable goal does not move it
    t.goal_ticks[3] = p.stance_ticks()[3];
    p.apply_joint_targets(&t);
    p.step(1.0);
    assert_eq!(p.servo_states().present_ticks[3], hi);
    // torque on again: error cleared, the servo goes back
    p.set_torque_enabled(3, true);
    p.step(2.0);
    let s = p.servo_states();
    assert_eq!(s.error_bits[3], 0);
    assert_eq!(s.torque_enabled[3], 1);
    assert!((i32::from(s.present_ticks[3]) - i32::from(p.stance_ticks()[3])).abs() <= 3);
}

#[test]
fn reset_stands_it_up_again_at_the_origin() {
    let (d, mut p) = plant();
    let start = p.truth();
    let mut t = stance_targets(&p);
    for leg in 0..3 {
        let ([mx, my], _) = d.mount(leg);
        let f = default_foot(&d, leg);
        let folded = [mx + (f[0] - mx) * 0.6, my + (f[1] - my) * 0.6, 0.06];
        t.goal_ticks[leg * 3..leg * 3 + 3].copy_from_slice(&leg_ticks(&d, leg, folded));
    }
    p.apply_joint_targets(&t);
    p.control(&SimControl {
        command: sim_command::FLOOR_STEP,
        floor_rpy_rad: [0.1, 0.0, 0.0],
        ..SimControl::default()
    });
    p.step(3.0);
    assert_eq!(p.truth().fallen, 1);
    p.control(&SimControl {
        command: sim_command::RESET,
        ..SimControl::default()
    });
    let after = p.truth();
    assert_eq!(after.fallen, 0);
    assert_eq!(after.floor_rpy_rad, [0.0; 3]);
    assert_eq!(after.contact, [1; LEGS]);
    for i in 0..3 {
        assert!((after.position_m[i] - start.position_m[i]).abs() < 1e-9);
    }
    assert!(after.sim_time_s > 2.9, "time goes on");
}

#[test]
fn bad_input_is_ignored_and_the_same_seed_gives_the_same_run() {
    let d = RobotDescription::phantomx();
    let mut a = Plant::new(&d, PlantConfig::default());
    let mut b = Plant::new(&d, PlantConfig::default());
    for p in [&mut a, &mut b] {
        p.step(f64::NAN);
        p.step(-1.0);
        p.step(f64::INFINITY);
        p.control(&SimControl {
            command: 200,
            ..SimControl::default()
        });
        p.control(&SimControl {
            command: sim_command::FLOOR_STEP,
            floor_rpy_rad: [f64::NAN, 0.05, 0.0],
            ..SimControl::default()
        });
        let mut t = JointTargets {
            goal_ticks: p.stance_ticks(),
            ..JointTargets::default()
        };
        t.goal_ticks[0] = u16::MAX;
        t.moving_speed = [u16::MAX; 18];
        p.apply_joint_targets(&t);
        p.step(1.0);
    }
    assert_eq!(a.imu_raw(), b.imu_raw());
    assert_eq!(a.truth(), b.truth());
    assert!(a.truth().position_m.iter().all(|v| v.is_finite()));
    // noise is there: two samples in a row differ
    let s1 = a.imu_raw();
    a.step(0.01);
    assert_ne!(s1.accel_m_s2, a.imu_raw().accel_m_s2);
}

#[test]
fn the_fused_yaw_drifts_at_the_rate_of_thesis_table_4_2() {
    // the plant's raw readings through the real imu pipeline (its 2 s start-up bias estimate, no
    // magnetometer, as the thesis's DMP): the drift that builds up after start-up is what stays
    let d = RobotDescription::phantomx();
    let mut config = PlantConfig::without_noise();
    config.imu.drift = true;
    let mut p = Plant::new(&d, config);
    p.apply_joint_targets(&stance_targets(&p));
    let mut imu_config = hexapod_imu::sim::SimConfig::new(&d);
    imu_config.use_mag = false;
    let mut imu = hexapod_imu::sim::SimSource::new(imu_config, 0);
    let mut run = |p: &mut Plant, seconds: u32| {
        let mut last = None;
        for _ in 0..seconds {
            p.step(1.0);
            for r in p.take_imu_raw() {
                let t = (r.sim_time_s * 1e9) as u64;
                last = imu.on_raw(&r.raw, t).sample.map(|s| s.0).or(last);
            }
        }
        last.expect("samples")
    };
    let yaw0 = run(&mut p, 60).rpy_rad[2];
    let s = run(&mut p, 200);
    let rate = (s.rpy_rad[2] - yaw0).to_degrees() / 200.0;
    assert!((rate + 3.51e-3).abs() < 0.3e-3, "yaw drift {rate} deg/s");
    assert!(
        p.truth().rpy_rad[2].abs() < 1e-6,
        "the body itself did not turn"
    );
    assert!(
        s.rpy_rad[0].abs() < 0.05f64.to_radians() && s.rpy_rad[1].abs() < 0.05f64.to_radians(),
        "{s:?}"
    );
    // standing still: the accelerometer reads gravity up, the gyro only the drift
    let raw = p.imu_raw();
    assert!((raw.accel_m_s2[2] - 9.81).abs() < 1e-6, "{raw:?}");
    assert!(
        (raw.gyro_rad_s[2] - (-3.51e-3f64).to_radians()).abs() < 1e-9,
        "{raw:?}"
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
    /// Any goals, speeds, floor commands and step sizes: finite outputs, no panic.
    #[test]
    fn any_input_keeps_the_plant_finite(
        goals in proptest::collection::vec(proptest::array::uniform18(0u16..=1100), 1..6),
        speeds in proptest::array::uniform18(0u16..=1100),
        roll in -2.0f64..2.0,
        pitch in -2.0f64..2.0,
        command in 0u8..5,
        dt in proptest::prop_oneof![0.0f64..0.5, proptest::strategy::Just(f64::NAN), proptest::strategy::Just(-1.0)],
    ) {
        let (_d, mut p) = plant();
        p.control(&SimControl {
            command,
            floor_rpy_rad: [roll, pitch, 0.0],
            duration_s: 0.3,
            ..SimControl::default()
        });
        for g in &goals {
            p.apply_joint_targets(&JointTargets {
                goal_ticks: *g,
                moving_speed: speeds,
                ..JointTargets::default()
            });
            p.step(dt);
            p.step(0.2);
        }
        let t = p.truth();
        let imu = p.imu_raw();
        proptest::prop_assert!(t.position_m.iter().chain(&t.orientation_xyzw).all(|v| v.is_finite()));
        proptest::prop_assert!(t.feet_world_m.iter().flatten().all(|v| v.is_finite()));
        proptest::prop_assert!(imu.accel_m_s2.iter().chain(&imu.gyro_rad_s).chain(&imu.mag_ut).all(|v| v.is_finite()));
        let s = p.servo_states();
        proptest::prop_assert!(s.present_ticks.iter().all(|t| *t <= 1023));
    }
}

#[test]
fn the_stance_solved_on_the_chain_is_the_one_the_controllers_ik_commands() {
    // two independent models (the chain's numeric inverse, the IK's closed form) agree on the
    // default stance to the tick, so the robot does not move when the first targets arrive
    let (d, p) = plant();
    let stance = p.stance_ticks();
    for leg in 0..LEGS {
        let ik = leg_ticks(&d, leg, default_foot(&d, leg));
        for j in 0..3 {
            assert!(
                stance[leg * 3 + j].abs_diff(ik[j]) <= 1,
                "leg {leg} joint {j}: plant {} vs ik {}",
                stance[leg * 3 + j],
                ik[j]
            );
        }
    }
}

fn gripping_plant(grip: bool) -> (RobotDescription, Plant) {
    let d = RobotDescription::phantomx();
    let mut config = PlantConfig::without_noise();
    config.body.grip = grip;
    let p = Plant::new(&d, config);
    (d, p)
}

/// How far each foot moved over the floor between two truths, metres.
fn foot_travel(a: &BodyTruth, b: &BodyTruth) -> [f64; LEGS] {
    core::array::from_fn(|leg| {
        let (p, q) = (a.feet_world_m[leg], b.feet_world_m[leg]);
        (p[0] - q[0]).hypot(p[1] - q[1])
    })
}

/// One leg turned against the five others, every foot standing: with gripping feet no foot
/// moves over the floor and the leg's joints yield instead (its present position shows the
/// disagreement); without, the fit's residual slides the feet.
#[test]
fn gripping_feet_stay_where_they_stand_and_the_joints_yield() {
    for (coxa, turn) in [(3usize, 6i32), (3, -6), (0, 8), (15, -8)] {
        let run = |grip: bool| {
            let (_, mut p) = gripping_plant(grip);
            p.step(0.3);
            let start = p.truth();
            let mut t = stance_targets(&p);
            t.goal_ticks[coxa] = (i32::from(t.goal_ticks[coxa]) + turn) as u16;
            p.apply_joint_targets(&t);
            p.step(1.0);
            let end = p.truth();
            assert_eq!(end.contact, [1; LEGS], "every foot stands");
            let present = p.servo_states().present_ticks[coxa];
            (
                foot_travel(&start, &end),
                i32::from(present) - i32::from(t.goal_ticks[coxa]),
            )
        };
        let (held, yield_ticks) = run(true);
        let (slid, _) = run(false);
        let worst_held = held.iter().copied().fold(0.0, f64::max);
        let worst_slid = slid.iter().copied().fold(0.0, f64::max);
        assert!(
            worst_held < 1e-5,
            "servo {coxa} {turn:+}: feet moved {held:?}"
        );
        assert!(
            worst_slid > 2e-4,
            "servo {coxa} {turn:+}: the old model slides: {slid:?}"
        );
        // the horn stands between where it was and its goal: the foot holds it back
        assert!(
            yield_ticks.signum() == -turn.signum() && yield_ticks.abs() >= 2,
            "servo {coxa} {turn:+}: {yield_ticks} ticks from the goal"
        );
    }
}

/// A foot put down on ground beyond the plane stands on it: lifted and lowered again over a
/// step, a ramp and bumps, it touches down where the ground is, not on the plane.
#[test]
fn a_foot_put_down_stands_on_the_terrain_under_it() {
    use hexapod_sim_plant::Feature;
    let d = RobotDescription::phantomx();
    let lf = default_foot(&d, 0);
    let cases = [
        Feature::Step {
            at_m: [lf[0] - 0.05, 0.0],
            heading_rad: 0.0,
            height_m: 0.02,
        },
        Feature::Step {
            at_m: [lf[0] - 0.05, 0.0],
            heading_rad: 0.0,
            height_m: -0.015,
        },
        Feature::Ramp {
            at_m: [lf[0] - 0.1, 0.0],
            heading_rad: 0.0,
            height_m: 0.04,
            length_m: 0.2,
        },
        Feature::Bumps {
            at_m: [0.05, 0.0],
            heading_rad: 0.0,
            height_m: 0.02,
            length_m: 0.05,
            seed: 7,
        },
    ];
    for feature in cases {
        let (_, mut p) = plant();
        p.step(0.3);
        assert!(p.add_terrain(feature));
        let mut t = stance_targets(&p);
        let mut up = lf;
        up[2] += 0.04;
        t.goal_ticks[0..3].copy_from_slice(&leg_ticks(&d, 0, up));
        p.apply_joint_targets(&t);
        p.step(1.0);
        assert_eq!(p.truth().contact[0], 0, "{feature:?}: LF is up");
        // down again, further than the plane: the ground stops it where it is
        let mut down = lf;
        down[2] -= 0.02;
        t.goal_ticks[0..3].copy_from_slice(&leg_ticks(&d, 0, down));
        p.apply_joint_targets(&t);
        p.step(1.5);
        let truth = p.truth();
        assert_eq!(truth.contact[0], 1, "{feature:?}: LF stands again");
        assert_eq!(truth.fallen, 0);
        let f = truth.feet_world_m[0];
        let ground = p.terrain().height_at(f[0], f[1]);
        assert!(
            (f[2] - ground).abs() < 1.5e-3,
            "{feature:?}: LF at z {:.4} over ground {ground:.4}",
            f[2]
        );
        assert!(
            ground.abs() > 0.004,
            "{feature:?}: the case puts LF on raised ground"
        );
    }
}

/// `hexapod/sim/control`'s terrain command: each kind adds its feature, flat and a reset clear
/// them, and a kind or a number the plant cannot use is refused with its reason.
#[test]
fn the_terrain_control_adds_features_and_refuses_bad_ones() {
    use hexapod_types::terrain_kind;
    let (_, mut p) = plant();
    let terrain = |kind: u8, height: f64, length: f64| SimControl {
        command: sim_command::TERRAIN,
        terrain: kind,
        terrain_at_m: [0.5, 0.0],
        terrain_height_m: height,
        terrain_length_m: length,
        terrain_seed: 4,
        ..SimControl::default()
    };
    assert_eq!(
        p.apply_control(&terrain(terrain_kind::STEP, 0.03, 0.0)),
        Ok(())
    );
    assert_eq!(p.terrain().height_at(0.6, 0.0), 0.03);
    assert_eq!(
        p.apply_control(&terrain(terrain_kind::RAMP, 0.02, 0.2)),
        Ok(())
    );
    assert!((p.terrain().height_at(0.6, 0.0) - 0.04).abs() < 1e-12);
    assert_eq!(
        p.apply_control(&terrain(terrain_kind::BUMPS, 0.02, 0.05)),
        Ok(())
    );
    assert_eq!(p.terrain().features().len(), 3);
    for bad in [
        terrain(9, 0.03, 0.0),
        terrain(terrain_kind::STEP, f64::NAN, 0.0),
        terrain(terrain_kind::RAMP, 0.02, 0.0),
        terrain(terrain_kind::BUMPS, 0.02, f64::INFINITY),
    ] {
        let e = p.apply_control(&bad).expect_err("refused");
        assert!(e.to_string().contains("terrain"), "{e}");
    }
    assert_eq!(
        p.terrain().features().len(),
        3,
        "nothing added by a refused one"
    );
    assert_eq!(
        p.apply_control(&terrain(terrain_kind::FLAT, 0.0, 0.0)),
        Ok(())
    );
    assert!(p.terrain().is_flat());
    p.apply_control(&terrain(terrain_kind::STEP, 0.03, 0.0))
        .expect("step");
    p.control(&SimControl {
        command: sim_command::RESET,
        ..SimControl::default()
    });
    assert!(p.terrain().is_flat(), "a reset makes the floor flat");
}
