//! One servo's step response against the thesis's identified model (equation 4.1, Table A.1):
//! the rise at the saturation speed, the settling, the short response delay, the moving-speed
//! limit and the stationary error under load.

use hexapod_sim_plant::servo::{SPEED_UNIT_DEG_S, Servo, ServoParams};
use hexapod_types::{RobotDescription, servo_error};

fn params() -> ServoParams {
    let d = RobotDescription::phantomx();
    let m = &d.servo.model;
    ServoParams {
        p: m.p,
        i: m.i,
        d: m.d,
        n: m.n,
        saturation_deg_s: m.saturation_deg_s,
        ts_s: m.sample_time_s,
        deg_per_tick: 300.0 / 1024.0,
        // the PhantomX description's reading: the gains apply to the error in ticks
        error_per_tick: 1.0,
        stall_torque_nm: 1.5,
        full_torque_error_ticks: 32.0,
        overload_time_s: 0.5,
        stall_speed_fraction: 0.05,
        max_tick: 1023,
        speed_limit_delay_s: 0.04,
    }
}

/// Positions (ticks) every 10 ms for `n` samples after the goal steps to `goal`.
fn response(s: &mut Servo, p: &ServoParams, goal: u16, n: usize, load_nm: f64) -> Vec<f64> {
    s.goal_tick = goal;
    (0..n)
        .map(|_| {
            s.tick(p, load_nm);
            s.position_ticks()
        })
        .collect()
}

#[test]
fn a_large_step_rises_at_the_saturation_speed_then_settles_exponentially() {
    let p = params();
    let mut s = Servo::new(212, [0, 1023], true);
    let x = response(&mut s, &p, 812, 300, 0.0);
    let dpt = p.deg_per_tick;
    // the rise between 20 % and 60 % of the 600-tick step is at the saturation speed
    let t20 = x
        .iter()
        .position(|v| *v >= 212.0 + 120.0)
        .expect("reaches 20 %");
    let t60 = x
        .iter()
        .position(|v| *v >= 212.0 + 360.0)
        .expect("reaches 60 %");
    let speed = (x[t60] - x[t20]) * dpt / ((t60 - t20) as f64 * p.ts_s);
    assert!(
        (speed - 336.88).abs() / 336.88 < 0.03,
        "rise speed {speed} deg/s"
    );
    // near the goal the error shrinks smoothly, and the filtered derivative (D < 0) adds D * de/dt
    // with de/dt = -u * e / dpt (e: error units per tick): u = P e_m / (1 + D e / dpt). In ticks
    // that is 11.1 deg/s per tick, so saturation ends at an error of 30 ticks, and from there the
    // error decays at 37.9 /s (a 26 ms time constant, an AX-12A's with its compliance slope of 32):
    // reaching 2 ticks takes ln(30 / 2) / 37.9 = 0.07 s more
    let out_per_tick = p.p * p.error_per_tick / (1.0 + p.d * p.error_per_tick / dpt);
    let sat_error_ticks = p.saturation_deg_s / out_per_tick;
    let gain = out_per_tick / dpt;
    let t_sat_end = x
        .iter()
        .position(|v| 812.0 - v <= sat_error_ticks)
        .expect("leaves saturation");
    let t_2 = x.iter().position(|v| 812.0 - v <= 2.0).expect("settles");
    let approach_s = (t_2 - t_sat_end) as f64 * p.ts_s;
    let expected = (sat_error_ticks / 2.0).ln() / gain;
    assert!(
        (approach_s - expected).abs() < 0.1,
        "approach {approach_s} s, expected {expected} s"
    );
    // the identified negative D, read in ticks, leaves the loop a little underdamped: the overshoot
    // stays under 3 % of the step and is gone when the servo has settled
    let peak = x.iter().copied().fold(f64::MIN, f64::max);
    assert!(peak - 812.0 < 0.03 * 600.0, "overshoot to {peak}");
    assert_eq!(s.present_tick(), 812);
    assert!(!s.moving());
}

#[test]
fn the_response_starts_with_the_short_delay_of_the_derivative_kick() {
    let p = params();
    let mut s = Servo::new(512, [0, 1023], true);
    let x = response(&mut s, &p, 712, 10, 0.0);
    // the first 10 ms: no progress towards the goal (thesis: about 10 ms of delay)
    assert!(x[0] <= 512.0, "{x:?}");
    // within 50 ms it is on its way at more than half the saturation speed
    let v = (x[5] - x[4]) * p.deg_per_tick / p.ts_s;
    assert!(v > 0.5 * p.saturation_deg_s, "{x:?}");
}

#[test]
fn the_moving_speed_register_limits_the_rise() {
    let p = params();
    let mut s = Servo::new(212, [0, 1023], true);
    s.moving_speed = 100;
    let x = response(&mut s, &p, 812, 200, 0.0);
    let v = (x[150] - x[50]) * p.deg_per_tick / (100.0 * p.ts_s);
    let expected = 100.0 * SPEED_UNIT_DEG_S;
    assert!((v - expected).abs() / expected < 0.02, "{v} vs {expected}");
}

#[test]
fn a_load_leaves_a_stationary_error_of_torque_over_stiffness() {
    let p = params();
    let load = 0.3;
    let mut s = Servo::new(512, [0, 1023], true);
    let x = response(&mut s, &p, 612, 400, load);
    let expected_ticks = load / p.stiffness_nm_per_deg() / p.deg_per_tick;
    let last = x[x.len() - 1];
    // pushed beyond the goal in the direction of the load, by tau / K (6.4 ticks here)
    assert!(
        (last - 612.0 - expected_ticks).abs() <= 1.0,
        "{last} vs 612 + {expected_ticks}"
    );
    assert!(expected_ticks > 5.0);
    // the opposite load, the opposite side
    let x = response(&mut s, &p, 612, 400, -load);
    assert!((x[x.len() - 1] - 612.0 + expected_ticks).abs() <= 1.0);
    assert_eq!(s.error_bits(), 0);
}

#[test]
fn an_impossible_load_overloads_and_the_servo_goes_limp() {
    let p = params();
    let mut s = Servo::new(512, [100, 900], true);
    // 2 N m against a 1.5 N m servo
    let x = response(&mut s, &p, 512, 600, -2.0);
    assert_eq!(
        s.error_bits() & servo_error::OVERLOAD,
        servo_error::OVERLOAD
    );
    assert!(!s.torque_enabled());
    // limp: the load drives it to the stop
    assert_eq!(x.last().copied(), Some(100.0));
    s.set_torque_enabled(true);
    assert_eq!(s.error_bits(), 0);
    let x = response(&mut s, &p, 512, 300, 0.0);
    assert!((x[x.len() - 1] - 512.0).abs() <= 1.0);
}

#[test]
fn a_speed_limit_delays_the_response_as_in_figure_4_7() {
    let p = params();
    // at 11.1 rpm (register 100) the servo waits 40 ms more before acting on a goal
    let mut s = Servo::new(512, [0, 1023], true);
    s.moving_speed = 100;
    s.command_goal(&p, 612);
    let mut x = Vec::new();
    for _ in 0..10 {
        s.tick(&p, 0.0);
        x.push(s.position_ticks());
    }
    assert!(
        x[..4].iter().all(|v| *v == 512.0),
        "no response for 40 ms: {x:?}"
    );
    assert!(x[9] > 513.0, "then it moves: {x:?}");
    // without a limit the goal is acted on in the first sample (the 10 ms is the model's own)
    let mut s = Servo::new(512, [0, 1023], true);
    s.command_goal(&p, 612);
    assert_eq!(s.goal_tick, 612);
    // a stream of goals is delayed, not starved: every 20 ms a new goal, 40 ms late each
    let mut s = Servo::new(512, [0, 1023], true);
    s.moving_speed = 200;
    for k in 1..=20u16 {
        s.command_goal(&p, 512 + 5 * k);
        s.tick(&p, 0.0);
        s.tick(&p, 0.0);
    }
    assert!(s.goal_tick >= 512 + 5 * 19, "{}", s.goal_tick);
}
