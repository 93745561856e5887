//! Issue 16's leg faults in the closed loop, judged on the simulated ground truth: one servo of
//! each leg in turn breaks mid-walk (silent, overloaded, overheated, on the coxa, femur or
//! tibia), through the plant's own fault injection (`sim_command::SERVO_FAULT`), with the
//! gait, IK and plant wired as the processes are (`hexapod_tests::ClosedLoop`).
//!
//! Asserted for every case: no fall and every tick within the safety rules
//! (`hexapod_tests::checks`, the five-legged rules while a leg is parked); the leg is parked;
//! on five legs the body walks at 40 % of the command or more with its heading drifting under
//! 3 degrees per 10 s; once the servo is healed the leg rejoins and six legs walk again.

// Helpers outside #[test] functions panic on a broken fixture, which is a test failure here.
#![allow(clippy::expect_used)]

use hexapod_tests::checks::Checker;
use hexapod_tests::{ClosedLoop, HarnessConfig};
use hexapod_types::{
    BodyTruth, LEGS, MotionCommand, RobotDescription, SimControl, servo_fault, sim_command,
};

const RATE_HZ: f64 = 50.0;
/// Walking from 1 s, the fault at 5 s, healed at 20 s, the run ends at 28 s (the rejoined leg
/// down, the six feet home and a stride of every leg).
const WALK_S: f64 = 1.0;
const BREAK_S: f64 = 5.0;
const HEAL_S: f64 = 20.0;
const END_S: f64 = 28.0;
/// The five-legged part measured: from 9 s (parked and shifted) to the heal.
const FIVE_FROM_S: f64 = 9.0;
/// The parked foot is off the ground (the ground truth's contact) on this share of it or more:
/// a dragged foot is off it on none (a parked corner foot with its coxa held touches at times).
const PARKED_UP_SHARE: f64 = 0.9;

/// What one case measured.
#[derive(Debug)]
struct Outcome {
    parked_at_s: Option<f64>,
    rejoined_at_s: Option<f64>,
    five_speed_m_s: f64,
    five_drift_deg_per_10s: f64,
    /// The share of the five-legged part with the parked foot off the ground (truth).
    parked_up_share: f64,
    six_after_heal: bool,
}

fn yaw(t: &BodyTruth) -> f64 {
    t.rpy_rad[2]
}

/// Least-squares slope of `y` over `x`.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

fn run(desc: &RobotDescription, servo: usize, fault: u8, cmd: &MotionCommand) -> Outcome {
    let mut lp = ClosedLoop::new(desc, &HarnessConfig::default()).expect("loop");
    let checker = Checker::new(desc);
    let period = 1.0 / RATE_HZ;
    let stand = MotionCommand::default();
    let id = desc.servo_id(servo / 3, servo % 3);
    let label = format!("{} {}", desc.joint_label(servo), servo_fault::name(fault));
    let mut out = Outcome {
        parked_at_s: None,
        rejoined_at_s: None,
        five_speed_m_s: 0.0,
        five_drift_deg_per_10s: 0.0,
        parked_up_share: 0.0,
        six_after_heal: false,
    };
    let mut up = 0usize;
    let (mut ts, mut along, mut headings) = (Vec::new(), Vec::new(), Vec::new());
    let (mut path, mut heading) = (0.0f64, 0.0f64);
    let mut prev: Option<BodyTruth> = None;
    let mut prev_joints = None;
    let mut lifted_after_heal = [false; LEGS];
    let end = (END_S * RATE_HZ) as usize;
    for k in 0..end {
        let t = k as f64 * period;
        if k == (BREAK_S * RATE_HZ) as usize || k == (HEAL_S * RATE_HZ) as usize {
            let f = if k == (BREAK_S * RATE_HZ) as usize {
                fault
            } else {
                servo_fault::NONE
            };
            lp.plant_mut().control(&SimControl {
                command: sim_command::SERVO_FAULT,
                servo_id: id,
                fault: f,
                ..SimControl::default()
            });
        }
        let c = if t < WALK_S { stand } else { *cmd };
        let (feet, joints, truth) = lp.step(&c);
        if let Err(e) = checker.check(&feet, &joints, &truth) {
            panic!("{label}, {:.2} s: {e}", t);
        }
        if let Some(p) = prev_joints
            && let Err(e) = checker.check_step(&p, &joints, period)
        {
            panic!("{label}, {:.2} s: {e}", t);
        }
        prev_joints = Some(joints);
        if feet.parked_leg != 0 {
            assert_eq!(
                usize::from(feet.parked_leg) - 1,
                servo / 3,
                "{label}: parked"
            );
            out.parked_at_s.get_or_insert(t);
        } else if out.parked_at_s.is_some() && out.rejoined_at_s.is_none() {
            out.rejoined_at_s = Some(t);
        }
        if let Some(p) = &prev {
            // the body's way along its own heading, and its heading unwrapped
            let d = [
                truth.position_m[0] - p.position_m[0],
                truth.position_m[1] - p.position_m[1],
            ];
            let (s, c) = yaw(p).sin_cos();
            let body = [c * d[0] + s * d[1], -s * d[0] + c * d[1]];
            let want = cmd.velocity_m_s;
            let want_len = want[0].hypot(want[1]).max(1e-9);
            path += (body[0] * want[0] + body[1] * want[1]) / want_len;
            let mut dy = yaw(&truth) - yaw(p);
            dy = (dy + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            heading += dy;
        }
        if (FIVE_FROM_S..HEAL_S).contains(&t) {
            up += usize::from(truth.contact[servo / 3] == 0);
            ts.push(t);
            along.push(path);
            headings.push(heading);
        }
        if out.rejoined_at_s.is_some() {
            for (l, p) in feet.phase.iter().enumerate() {
                lifted_after_heal[l] |= *p == hexapod_types::phase::SWING;
            }
        }
        prev = Some(truth);
    }
    out.parked_up_share = up as f64 / ts.len().max(1) as f64;
    out.five_speed_m_s = slope(&ts, &along);
    out.five_drift_deg_per_10s = slope(&ts, &headings).to_degrees() * 10.0;
    out.six_after_heal = lifted_after_heal.iter().all(|l| *l);
    out
}

fn check_cases(cmd: &MotionCommand, what: &str) {
    // a different joint and failure for each leg, so every joint and every failure is broken
    // on two legs
    let cases: Vec<(usize, usize)> = (0..LEGS).map(|leg| (leg * 3 + leg % 3, leg % 3)).collect();
    check_these(cmd, what, &cases);
}

const FAULTS: [u8; 3] = [
    servo_fault::SILENT,
    servo_fault::OVERLOAD,
    servo_fault::OVERHEAT,
];

/// Runs each `(servo index, failure index into FAULTS)` case and judges it ([`judge`]).
fn check_these(cmd: &MotionCommand, what: &str, cases: &[(usize, usize)]) {
    let desc = RobotDescription::phantomx();
    let speed = cmd.velocity_m_s[0].hypot(cmd.velocity_m_s[1]);
    let mut failed = Vec::new();
    for &(servo, k) in cases {
        let fault = FAULTS[k];
        let o = run(&desc, servo, fault, cmd);
        let label = format!(
            "{what}, {} {}",
            desc.joint_label(servo),
            servo_fault::name(fault)
        );
        eprintln!("{label}: {o:?}");
        if let Err(e) = judge(&o, speed, 0.4) {
            failed.push(format!("{label}: {e}"));
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}

/// The bounds for one case (`share`: of the command on five legs): the first one
/// missed, in words.
fn judge(o: &Outcome, speed: f64, share: f64) -> Result<(), String> {
    let parked = o.parked_at_s.ok_or("never parked")?;
    if parked >= BREAK_S + 1.5 {
        return Err(format!("parked at {parked:.2} s"));
    }
    if o.five_speed_m_s < share * speed {
        return Err(format!(
            "{:.4} m/s on five legs against {speed} commanded",
            o.five_speed_m_s
        ));
    }
    if o.five_drift_deg_per_10s.abs() >= 3.0 {
        return Err(format!(
            "heading drifted {:+.2} deg per 10 s on five legs",
            o.five_drift_deg_per_10s
        ));
    }
    if o.parked_up_share < PARKED_UP_SHARE {
        return Err(format!(
            "the parked foot off the ground on {:.0} % of the five-legged part",
            100.0 * o.parked_up_share
        ));
    }
    let rejoined = o.rejoined_at_s.ok_or("never rejoined")?;
    if rejoined >= HEAL_S + 3.0 {
        return Err(format!("rejoined at {rejoined:.2} s"));
    }
    if !o.six_after_heal {
        return Err("not every leg stepped after the heal".into());
    }
    Ok(())
}

#[test]
fn a_servo_of_each_leg_breaks_walking_forward_and_five_legs_walk_on() {
    check_cases(
        &MotionCommand {
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        },
        "forward",
    );
}

/// Every servo of every leg failing, silent and limp, walking forward (overload and overheating
/// both cut the torque: each is taken on every other leg). A silent femur or tibia holds its last
/// goal, and its leg parks where the other two servos can lift the foot with it there
/// (`Gait::set_held_park`). Before, a middle leg's held femur left its foot on the ground and
/// five legs dragged it at 0.014-0.016 m/s of the 0.05 commanded.
fn every_leg_breaking(joint: usize) {
    let cases: Vec<(usize, usize)> = (0..LEGS)
        .flat_map(|leg| [(leg * 3 + joint, 0), (leg * 3 + joint, 1 + leg % 2)])
        .collect();
    check_these(
        &MotionCommand {
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        },
        "forward",
        &cases,
    );
}

#[test]
fn every_coxa_breaking_silent_or_limp_five_legs_walk_on() {
    every_leg_breaking(0);
}

#[test]
fn every_femur_breaking_silent_or_limp_five_legs_walk_on() {
    every_leg_breaking(1);
}

#[test]
fn every_tibia_breaking_silent_or_limp_five_legs_walk_on() {
    every_leg_breaking(2);
}

#[test]
fn a_servo_of_each_leg_breaks_walking_sideways_and_five_legs_walk_on() {
    check_cases(
        &MotionCommand {
            velocity_m_s: [0.0, -0.05],
            ..MotionCommand::default()
        },
        "right",
    );
}

/// The other six of the eight directions: left, backward and the four diagonals (walking
/// towards and away from a parked middle leg's side is where five legs stand narrowest).
#[test]
fn a_servo_of_each_leg_breaks_walking_in_the_other_directions_and_five_legs_walk_on() {
    for k in [1, 2, 3, 4, 5, 7] {
        let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
        check_cases(
            &MotionCommand {
                velocity_m_s: [0.05 * a.cos(), 0.05 * a.sin()],
                ..MotionCommand::default()
            },
            &format!("at {} deg", k * 45),
        );
    }
}

/// A fast command, 0.1 m/s in each of the 8 directions: five legs walk at 40 % of it or more.
/// Two legs swing together where the three left standing hold the body (up to 0.05 m/s), and a
/// parked middle leg's side neighbours gather towards it; one at a time at up to 0.035 m/s made
/// 27-37 % of this command, and a middle leg's walks away from its side 7-25 % on the way here.
#[test]
fn a_servo_of_each_leg_breaks_walking_fast_in_every_direction_and_five_legs_walk_on() {
    let speed = 0.1;
    for k in 0..8 {
        let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
        check_cases(
            &MotionCommand {
                velocity_m_s: [speed * a.cos(), speed * a.sin()],
                ..MotionCommand::default()
            },
            &format!("at {} deg, {speed} m/s", k * 45),
        );
    }
}

/// One servo failure of a scenario run on the wire face, as the bus must see it.
struct WireFault {
    what: &'static str,
    /// The leg the gait must park (1-based, as `FootTargets::parked_leg`).
    leg: u8,
    /// The servo's index in `ServoStates`.
    index: usize,
    /// `None`: the servo goes silent (offline); `Some(bit)`: it answers with that error bit.
    bit: Option<u8>,
    from_s: f64,
    heal_s: f64,
}

/// Runs `scenario` on `launch/sim-wire.toml` in sim time and asserts, for each fault in turn:
/// the bus reports it (offline, or its error bit), the gait parks that leg within 1.5 s until
/// the heal and takes it back within 2.5 s of it, and on five legs the body walks forward at 40 %
/// of 0.05 m/s or more (from the ground truth); no fall; the gait's notices in the output.
fn faults_on_the_wire(
    scenario: &str,
    tag: &str,
    faults: &[WireFault],
) -> hexapod_tests::sim_run::SimRun {
    use hexapod_recorder::AnyMessage;
    use hexapod_tests::sim_run::run_wire_in_sim_time;
    use hexapod_types::{services, time::SIM_EPOCH_NS};
    let run = run_wire_in_sim_time(scenario, tag).expect("the wire set in sim time");
    let at = |stamp_ns: u64| (stamp_ns.saturating_sub(SIM_EPOCH_NS)) as f64 * 1e-9;
    let feet = run.messages_on(services::GAIT_FEET, |m| match m {
        AnyMessage::FootTargets(f) => Some(*f),
        _ => None,
    });
    let states = run.messages_on(services::SERVO_STATE, |m| match m {
        AnyMessage::ServoStates(s) => Some(*s),
        _ => None,
    });
    let mut last = u8::MAX;
    for f in &feet {
        if f.parked_leg != last {
            eprintln!(
                "{:.2} s: parked leg {}",
                at(f.header.stamp_ns),
                f.parked_leg
            );
            last = f.parked_leg;
        }
    }
    let parked_during = |leg: u8, from: f64, to: f64| {
        let during: Vec<_> = feet
            .iter()
            .filter(|f| (from..to).contains(&at(f.header.stamp_ns)))
            .collect();
        !during.is_empty() && during.iter().all(|f| f.parked_leg == leg)
    };
    let truth = run.truth();
    assert!(
        truth.iter().all(|t| t.fallen == 0),
        "{scenario}: the robot fell"
    );
    let x_at = |t: f64| {
        truth
            .iter()
            .min_by(|a, b| {
                (a.sim_time_s - t)
                    .abs()
                    .total_cmp(&(b.sim_time_s - t).abs())
            })
            .map(|s| s.position_m[0])
            .expect("truth")
    };
    for f in faults {
        let what = f.what;
        assert!(
            parked_during(f.leg, f.from_s + 1.5, f.heal_s),
            "{what}: leg {} not parked through the fault",
            f.leg
        );
        assert!(
            parked_during(0, f.heal_s + 2.5, f.heal_s + 4.0),
            "{what}: the leg did not rejoin within 2.5 s of the heal"
        );
        let seen = states.iter().any(|s| {
            (f.from_s + 0.5..f.heal_s).contains(&at(s.header.stamp_ns))
                && match f.bit {
                    None => s.online[f.index] == 0,
                    Some(bit) => s.error_bits[f.index] & bit != 0,
                }
        });
        assert!(seen, "{what}: the bus never reported it");
        let parked: Vec<_> = truth
            .iter()
            .filter(|t| (f.from_s + 1.5..f.heal_s).contains(&t.sim_time_s))
            .collect();
        let up = parked
            .iter()
            .filter(|t| t.contact[usize::from(f.leg) - 1] == 0)
            .count() as f64
            / parked.len().max(1) as f64;
        eprintln!(
            "{scenario}, {what}: the parked foot up on {:.1} % of the samples",
            100.0 * up
        );
        assert!(
            up >= 0.95,
            "{what}: the parked foot up on {:.1} %",
            100.0 * up
        );
        // from 4 s after the fault (parked, the body shifted) to the heal
        let (from, to) = (f.from_s + 4.0, f.heal_s);
        let speed = (x_at(to) - x_at(from)) / (to - from);
        eprintln!("{scenario}, {what}: {speed:.4} m/s forward on five legs");
        assert!(speed >= 0.02, "{what}: {speed:.4} m/s on five legs");
    }
    assert!(
        run.output.contains("walking on five legs") && run.output.contains("rejoined"),
        "the gait's notices are not in the output:\n{}",
        run.output
    );
    run
}

/// The same through the real processes, with the real servo-bus on the sim's wire face
/// (`launch/sim-wire.toml`, in sim time): `launch/scenarios/leg-fault.toml` walks forward at
/// 0.05 m/s while LM femur (ID 15) overloads from 4 to 14 s and RF coxa (ID 2) goes silent on
/// the wire from 18 to 26 s. The bus reports each (the silent servo offline, the overloaded one
/// with its bit and without torque), the gait parks that leg and walks on five at 40 % of the
/// command or more, and takes it back once the bus has its servo healthy again; no fall.
#[test]
fn on_the_wire_the_real_servo_bus_reports_the_failure_and_five_legs_walk_on() {
    use hexapod_types::servo_error;
    faults_on_the_wire(
        "launch/scenarios/leg-fault.toml",
        "leg-fault-wire",
        &[
            WireFault {
                what: "LM femur overloaded",
                leg: 2,
                index: 4,
                bit: Some(servo_error::OVERLOAD),
                from_s: 4.0,
                heal_s: 14.0,
            },
            WireFault {
                what: "RF coxa silent",
                leg: 4,
                index: 9,
                bit: None,
                from_s: 18.0,
                heal_s: 26.0,
            },
        ],
    );
}

/// A leg failing on rough ground through the real processes: `launch/scenarios/rough-fault.toml`
/// walks forward at 0.05 m/s onto `rough.toml`'s +-2 cm bumps while LR tibia (ID 11) overheats
/// from 8 to 16 s and RM femur (ID 16) goes silent on the wire from 20 to 27 s. Besides
/// everything the flat run asserts: the feet stand on the bumps' heights (stance samples more than
/// 5 mm off the plane, while five legs carry the body too) and the IK solved every target exactly.
#[test]
fn on_the_wire_a_leg_failing_on_the_bumps_is_parked_and_five_legs_walk_on() {
    use hexapod_types::servo_error;
    let run = faults_on_the_wire(
        "launch/scenarios/rough-fault.toml",
        "rough-fault-wire",
        &[
            WireFault {
                what: "LR tibia overheated",
                leg: 3,
                index: 8,
                bit: Some(servo_error::OVERHEAT),
                from_s: 8.0,
                heal_s: 16.0,
            },
            WireFault {
                what: "RM femur silent",
                leg: 5,
                index: 13,
                bit: None,
                from_s: 20.0,
                heal_s: 27.0,
            },
        ],
    );
    let (five, all) = (
        run.stance_samples_off_the_plane(0.005, 12.0, 16.0),
        run.stance_samples_off_the_plane(0.005, 0.0, 32.0),
    );
    eprintln!("{all} stance samples off the plane, {five} of them on five legs (12-16 s)");
    assert!(
        all > 1000 && five > 100,
        "{all} stance samples on the bumps, {five} on five legs"
    );
    if let Err(e) = run.ik_exact(50 * 18) {
        panic!("{e}");
    }
}

/// Turning with a servo of each leg failing (the same six cases as `check_cases`): on the spot
/// both ways at 0.2 and 0.5 rad/s, and walking while turning. On five legs the yaw rate is capped
/// at 0.3 rad/s (`LegFaultConfig::yaw_rate_rad_s`), so a turn above 0.75 rad/s gets less than
/// 40 % by design. Asserted: parked, rejoined, every leg steps after the heal, the parked foot
/// up, and on five legs the yaw rate (and the path along the walk's direction) 40 % of the
/// command or more on the spot, 35 % walking while turning (measured: on the spot 95-100 % at
/// 0.2 rad/s and 57-60 % at 0.5; walking while turning 41-100 %).
#[test]
fn a_servo_of_each_leg_breaks_turning_and_five_legs_turn_on() {
    let desc = RobotDescription::phantomx();
    let mut failed = Vec::new();
    for (v, w, share) in [
        ([0.0, 0.0], 0.2, 0.4),
        ([0.0, 0.0], -0.2, 0.4),
        ([0.0, 0.0], 0.5, 0.4),
        ([0.0, 0.0], -0.5, 0.4),
        ([0.04, 0.0], 0.3, 0.35),
        ([0.0, 0.03], -0.2, 0.35),
    ] {
        let cmd = MotionCommand {
            velocity_m_s: v,
            yaw_rate_rad_s: w,
            ..MotionCommand::default()
        };
        for leg in 0..LEGS {
            let servo = leg * 3 + leg % 3;
            let o = run(&desc, servo, FAULTS[leg % 3], &cmd);
            let yaw_rate = (o.five_drift_deg_per_10s / 10.0).to_radians();
            let speed = v[0].hypot(v[1]);
            let label = format!("{v:?} m/s, {w} rad/s, {}", desc.joint_label(servo));
            eprintln!(
                "{label}: yaw {yaw_rate:.3} rad/s ({:.0} %), {:.4} m/s along, {o:?}",
                100.0 * yaw_rate / w,
                o.five_speed_m_s
            );
            let problem = if o.parked_at_s.is_none_or(|t| t >= BREAK_S + 1.5) {
                Some("not parked in time".to_string())
            } else if yaw_rate / w < share {
                Some(format!("yaw {yaw_rate:.3} rad/s on five legs"))
            } else if speed > 0.0 && o.five_speed_m_s < share * speed {
                Some(format!("{:.4} m/s along on five legs", o.five_speed_m_s))
            } else if o.parked_up_share < PARKED_UP_SHARE {
                Some(format!("parked foot up on {:.2}", o.parked_up_share))
            } else if o.rejoined_at_s.is_none_or(|t| t >= HEAL_S + 3.0) || !o.six_after_heal {
                Some("did not rejoin".to_string())
            } else {
                None
            };
            if let Some(p) = problem {
                failed.push(format!("{label}: {p}"));
            }
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}
