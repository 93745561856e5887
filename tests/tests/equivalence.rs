//! The thesis's processor-in-the-loop check (Figure 4.11) for our stack: for the same scenario,
//! the multi-process run (`hexapod-launch launch/sim.toml`, real time, iceoryx2) and the
//! libraries run in this process give the same foot and joint targets, sample for sample.
//!
//! Real-time processes see a command change on whichever control tick comes after it arrives,
//! and the IMU sample that happened to be newest, so the in-process run cannot simply replay the
//! scenario's clock and expect equal ticks. The check is made where it can be exact:
//! - IK: every recorded FootTargets through `hexapod_ik` equals the recorded JointTargets of the
//!   same seq, bit for bit (the recording's JSON floats read back exactly).
//! - Gait: each recorded FootTargets carries the origin stamp of the command it was computed
//!   from, so the command sequence the gait process saw is known tick by tick; replayed through
//!   `hexapod_gait` it gives the recorded foot targets exactly. The IMU sample it used is not
//!   stamped into its output: the replay takes the newest sample published before the tick and,
//!   when that does not reproduce the output (it arrived in the same instant as the tick and was
//!   read after it), the one before. Only the balancing modes read the IMU.
//! - The in-process chain (the harness's `ClosedLoop`: gait, IK and the plant in lockstep) on
//!   those recorded inputs: every joint target equal to the recorded one, bit for bit.
//! - The harness's closed loop with its own plant's IMU, on the recorded command sequence: the
//!   joint targets equal the recorded ones exactly while no balancing mode reads the IMU. While
//!   balancing, the harness's plant gives the gait the attitude of exactly the tick, the plant
//!   process its newest sample on its own 100 Hz clock: as old as measured in the run (typically
//!   up to 20 ms, more on a loaded machine), plus up to one period for the plant process
//!   applying the joints late. Right after a floor step the body turns at hundreds of degrees
//!   per second for a moment, far faster than the floor estimate may follow (its rate limit,
//!   0.5 rad/s = 0.57 degrees per period), so each period of offset is one rate-limited step of
//!   the estimate. The tolerance at each tick is that many steps, from the oldest sample of the
//!   last 0.5 s (five time constants of the balance loop), on the floor estimate (two steps at the
//!   usual 20 ms age: 1.15 degrees), that angle times the farthest foot's distance from the
//!   body's centre on the feet (about 7 mm), and that distance over the shorter of femur and
//!   tibia on the joints (about 21 ticks). Measured over seven runs: 0.11-0.57 degrees,
//!   0.7-3.8 mm, 2-10 ticks.
//!
//! The scenario-clock view is printed as figures: how many control ticks late (or early) each
//! segment change reached the gait compared with the scenario's own times.

use std::collections::BTreeMap;
use std::sync::OnceLock;
use std::time::Duration;

use hexapod_gait::{Gait, GaitConfig};
use hexapod_ik::{Ik, IkOptions};
use hexapod_recorder::{AnyMessage, Recording};
use hexapod_remote::scenario::Scenario;
use hexapod_tests::sim_run::{SimRun, run_sim, workspace_root};
use hexapod_tests::{ClosedLoop, HarnessConfig};
use hexapod_types::{
    FootTargets, GaitMode, Header, ImuSample, JointTargets, MotionCommand, RobotDescription,
    SimControl, motion_flags,
};

/// The gait process's command timeout (hexapod-gait's `COMMAND_TIMEOUT`).
const COMMAND_TIMEOUT_NS: u64 = 500_000_000;
/// The gait process's IMU age limit (hexapod-gait's `IMU_TIMEOUT_NS`).
const IMU_TIMEOUT_NS: u64 = 200_000_000;

fn smoke_path() -> std::path::PathBuf {
    workspace_root().join("launch/scenarios/smoke.toml")
}

fn run() -> &'static SimRun {
    static RUN: OnceLock<Result<SimRun, String>> = OnceLock::new();
    match RUN.get_or_init(|| {
        run_sim(&smoke_path(), "equiv", 30.0, Duration::from_secs(150))
            .map_err(|e| format!("{e:#}"))
    }) {
        Ok(r) => {
            assert_eq!(r.status.code(), Some(0), "launcher output:\n{}", r.output);
            r
        }
        Err(e) => panic!("the sim set did not run: {e}"),
    }
}

fn feet(rec: &Recording) -> Vec<FootTargets> {
    let mut v: Vec<FootTargets> = rec
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::FootTargets(f) => Some(f),
            _ => None,
        })
        .collect();
    v.sort_by_key(|f| f.header.seq);
    v
}

fn joints(rec: &Recording) -> BTreeMap<u64, JointTargets> {
    rec.messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::JointTargets(j) => Some((j.header.seq, j)),
            _ => None,
        })
        .collect()
}

fn contiguous(feet: &[FootTargets]) {
    for w in feet.windows(2) {
        assert_eq!(
            w[1].header.seq,
            w[0].header.seq + 1,
            "foot targets lost in the recording"
        );
    }
}

/// A stop that keeps the mode of the last command (hexapod-gait's `stop_from`).
fn stop_from(c: &MotionCommand) -> MotionCommand {
    MotionCommand {
        velocity_m_s: [0.0; 2],
        yaw_rate_rad_s: 0.0,
        height_rate_m_s: 0.0,
        flags: motion_flags::STOP,
        ..*c
    }
}

/// The command the gait process ran each recorded tick, from the origin its output carries.
fn commands_seen(rec: &Recording, feet: &[FootTargets]) -> Vec<MotionCommand> {
    let by_origin: BTreeMap<u64, MotionCommand> = rec
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::MotionCommand(c) => {
                Some((hexapod_types::time::carried_origin(&c.header), c))
            }
            _ => None,
        })
        .collect();
    feet.iter()
        .map(|f| {
            if f.header.origin_ns == 0 {
                return stop_from(&MotionCommand::default());
            }
            let c = by_origin.get(&f.header.origin_ns).unwrap_or_else(|| {
                panic!(
                    "foot targets seq {} carry origin {} of no recorded command",
                    f.header.seq, f.header.origin_ns
                )
            });
            if f.header.stamp_ns.saturating_sub(c.header.stamp_ns) > COMMAND_TIMEOUT_NS {
                stop_from(c)
            } else {
                *c
            }
        })
        .collect()
}

fn imu_samples(rec: &Recording) -> Vec<ImuSample> {
    let mut v: Vec<ImuSample> = rec
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::ImuSample(s) => Some(s),
            _ => None,
        })
        .collect();
    v.sort_by_key(|s| s.header.stamp_ns);
    v
}

/// The IMU samples the gait may have read before the tick that published at `stamp`: the
/// newest one first, then older ones back to the gait's own age limit (its loop may be
/// descheduled between reading the IMU and publishing, more so on a loaded machine), and none.
fn imu_candidates(imu: &[ImuSample], stamp: u64) -> Vec<Option<ImuSample>> {
    let n = imu.partition_point(|s| s.header.stamp_ns <= stamp);
    let mut out: Vec<Option<ImuSample>> = imu[..n]
        .iter()
        .rev()
        .take_while(|s| stamp.saturating_sub(s.header.stamp_ns) <= IMU_TIMEOUT_NS)
        .map(|s| Some(*s))
        .collect();
    out.push(None);
    out
}

fn without_header(mut f: FootTargets) -> FootTargets {
    f.header = Header::default();
    f
}

fn same_joints(a: &JointTargets, b: &JointTargets) -> bool {
    a.angles_rad
        .iter()
        .zip(&b.angles_rad)
        .all(|(x, y)| x.to_bits() == y.to_bits())
        && a.goal_ticks == b.goal_ticks
        && a.moving_speed == b.moving_speed
        && a.leg_status == b.leg_status
}

/// The gait's ticks before the recorder listened: the gait starts before the remote, so they ran
/// without a command (a stop at the default stance).
fn pre_roll(gait: &mut Gait, feet: &[FootTargets]) {
    let first = feet.first().map_or(1, |f| f.header.seq);
    for _ in 1..first {
        gait.step(&stop_from(&MotionCommand::default()), None);
    }
}

#[test]
fn ik_library_gives_every_recorded_joint_target_exactly() {
    let r = run();
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    let joints = joints(&r.recording);
    contiguous(&feet);
    assert!(feet.len() >= 400, "{} foot targets", feet.len());
    let mut ik = Ik::new(&desc, IkOptions::default());
    for f in &feet {
        let mine = ik.solve(f);
        let rec = joints
            .get(&f.header.seq)
            .unwrap_or_else(|| panic!("no joint targets for foot targets seq {}", f.header.seq));
        assert!(
            same_joints(&mine, rec),
            "seq {}: library {mine:?}\nrecorded {rec:?}",
            f.header.seq
        );
        assert_eq!(
            rec.header.origin_ns,
            hexapod_types::time::carried_origin(&f.header),
            "the origin is carried"
        );
    }
    eprintln!(
        "IK: {} of {} joint targets equal, bit for bit",
        feet.len(),
        feet.len()
    );
}

/// What replaying the gait process's inputs through the library gave.
struct GaitReplay {
    /// Per recorded tick, the IMU sample that reproduced the process's output.
    imu_used: Vec<Option<ImuSample>>,
    /// Ticks in a balancing mode (the only ones that read the IMU).
    balancing: usize,
    /// Ticks where the newest sample did not reproduce the output and an older one did.
    older_imu: usize,
    /// The oldest sample used, counted back from the newest (0 = the newest).
    deepest: usize,
}

/// Replays the recorded command and IMU streams through `hexapod_gait` as the gait process saw
/// them; the first tick whose output differs is an error.
fn replay_gait(
    desc: &RobotDescription,
    rec: &Recording,
    feet: &[FootTargets],
) -> Result<GaitReplay, String> {
    let cmds = commands_seen(rec, feet);
    let imu = imu_samples(rec);
    let mut gait = Gait::new(desc, GaitConfig::at_rate(50.0)).map_err(|e| e.to_string())?;
    pre_roll(&mut gait, feet);
    let mut out = GaitReplay {
        imu_used: Vec::with_capacity(feet.len()),
        balancing: 0,
        older_imu: 0,
        deepest: 0,
    };
    for (f, cmd) in feet.iter().zip(&cmds) {
        let want = without_header(*f);
        let cands = imu_candidates(&imu, f.header.stamp_ns);
        let mut hit = None;
        for (i, cand) in cands.iter().enumerate() {
            let mut g = gait.clone();
            if g.step(cmd, cand.as_ref()) == want {
                hit = Some((i, g));
                break;
            }
            // outside the balancing modes the IMU is not read: one try is the answer
            if !matches!(g.mode(), GaitMode::BalanceStand | GaitMode::BalanceWalk) {
                break;
            }
        }
        let Some((i, g)) = hit else {
            let mine = gait.clone().step(cmd, cands[0].as_ref());
            return Err(format!(
                "seq {}: the library gives\n{mine:?}\nthe process gave\n{want:?}\nfor {cmd:?}",
                f.header.seq
            ));
        };
        if matches!(g.mode(), GaitMode::BalanceStand | GaitMode::BalanceWalk) {
            out.balancing += 1;
        }
        out.older_imu += usize::from(i > 0);
        out.deepest = out.deepest.max(i);
        out.imu_used.push(cands[i]);
        gait = g;
    }
    Ok(out)
}

#[test]
fn gait_library_gives_every_recorded_foot_target_exactly() {
    let r = run();
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    contiguous(&feet);
    let replay = replay_gait(&desc, &r.recording, &feet).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "gait: {} of {} foot targets equal exactly; {} balancing ticks, {} of them with an IMU sample older than the newest (at most {} back)",
        feet.len(),
        feet.len(),
        replay.balancing,
        replay.older_imu,
        replay.deepest
    );
    assert!(
        replay.balancing >= 50,
        "the smoke scenario balances for 2 s ({} ticks)",
        replay.balancing
    );
}

#[test]
fn in_process_chain_on_the_recorded_inputs_gives_every_recorded_joint_target_exactly() {
    let r = run();
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    contiguous(&feet);
    let joints = joints(&r.recording);
    let cmds = commands_seen(&r.recording, &feet);
    let replay = replay_gait(&desc, &r.recording, &feet).unwrap_or_else(|e| panic!("{e}"));
    let mut lp = ClosedLoop::new(&desc, &HarnessConfig::default()).expect("loop");
    let first = feet.first().map_or(1, |f| f.header.seq);
    for _ in 1..first {
        lp.step_with_imu(&stop_from(&MotionCommand::default()), None);
    }
    for ((f, cmd), imu) in feet.iter().zip(&cmds).zip(&replay.imu_used) {
        let (_, mine, _) = lp.step_with_imu(cmd, imu.as_ref());
        let rec = &joints[&f.header.seq];
        assert!(
            same_joints(&mine, rec),
            "seq {}: in-process {mine:?}\nrecorded {rec:?}",
            f.header.seq
        );
    }
    eprintln!(
        "chain on recorded inputs: {} of {} joint targets equal bit for bit",
        feet.len(),
        feet.len()
    );
}

#[test]
fn in_process_closed_loop_gives_the_recorded_joint_targets_within_tolerance() {
    let r = run();
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    contiguous(&feet);
    let joints = joints(&r.recording);
    let cmds = commands_seen(&r.recording, &feet);
    let events: Vec<SimControl> = r
        .recording
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::SimControl(c) => Some(c),
            _ => None,
        })
        .collect();
    let mut lp = ClosedLoop::new(&desc, &HarnessConfig::default()).expect("loop");
    let first = feet.first().map_or(1, |f| f.header.seq);
    for _ in 1..first {
        lp.step(&stop_from(&MotionCommand::default()));
    }
    // The tolerances, from the floor estimate's rate limit. The harness's plant gives the
    // attitude of exactly the tick; the process's sample was as old as measured here (plus up to
    // one period for the plant process applying the joints late), and each period of offset is at
    // most one rate-limited step of the floor estimate. The balance loop (gain 0.2 per period)
    // forgets an offset with a time constant of about five periods, so each tick takes the
    // oldest sample of the last `AGE_WINDOW` ticks (five time constants). A floor estimate that
    // differs by `floor_tol` tilts a foot at `lever` from the body's centre by
    // `lever * floor_tol`, which turns a joint by at most that over the shorter of femur and tibia.
    const AGE_WINDOW: usize = 25;
    let replay = replay_gait(&desc, &r.recording, &feet).unwrap_or_else(|e| panic!("{e}"));
    let cfg = GaitConfig::at_rate(50.0);
    let period_ns = 1e9 / cfg.rate_hz;
    let ages: Vec<u64> = feet
        .iter()
        .zip(&replay.imu_used)
        .map(|(f, s)| s.map_or(0, |s| f.header.stamp_ns.saturating_sub(s.header.stamp_ns)))
        .collect();
    let lever = feet
        .iter()
        .flat_map(|f| {
            f.feet_m
                .iter()
                .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        })
        .fold(0.0, f64::max);
    let tick_rad = desc.servo.range_deg.to_radians() / f64::from(desc.servo.ticks);
    let segment = desc.geometry.femur_m.min(desc.geometry.tibia_m);
    // (floor rad, foot m, joint ticks) allowed at tick `k`
    let tolerance = |k: usize| {
        let age = ages[k.saturating_sub(AGE_WINDOW)..=k]
            .iter()
            .copied()
            .max()
            .unwrap_or(0);
        let periods = 1.0 + (age as f64 / period_ns).ceil();
        let floor = periods * cfg.max_floor_rate_rad_s / cfg.rate_hz;
        let foot = lever * floor;
        (floor, foot, (foot / segment / tick_rad).ceil() as i32)
    };
    let (mut tol_lo, mut tol_hi) = (i32::MAX, 0i32);
    let mut next_event = 0;
    let (mut exact, mut balance_ticks, mut worst) = (0usize, 0usize, 0i32);
    let (mut worst_floor, mut worst_foot, mut over) = (0.0f64, 0.0f64, 0usize);
    for (k, (f, cmd)) in feet.iter().zip(&cmds).enumerate() {
        while let Some(e) = events
            .get(next_event)
            .filter(|e| e.header.stamp_ns < f.header.stamp_ns)
        {
            lp.plant_mut().control(e);
            next_event += 1;
        }
        let (mine_feet, mine, _) = lp.step(cmd);
        let rec = &joints[&f.header.seq];
        let diff = mine
            .goal_ticks
            .iter()
            .zip(&rec.goal_ticks)
            .map(|(a, b)| (i32::from(*a) - i32::from(*b)).abs())
            .max()
            .unwrap_or(0);
        let balancing =
            f.mode == GaitMode::BalanceStand as u8 || f.mode == GaitMode::BalanceWalk as u8;
        if balancing {
            balance_ticks += 1;
            let (floor_tol, foot_tol, tick_tol) = tolerance(k);
            tol_lo = tol_lo.min(tick_tol);
            tol_hi = tol_hi.max(tick_tol);
            worst = worst.max(diff);
            let floor_diff = (0..2)
                .map(|i| (mine_feet.floor_roll_pitch_rad[i] - f.floor_roll_pitch_rad[i]).abs())
                .fold(0.0, f64::max);
            worst_floor = worst_floor.max(floor_diff);
            let foot_diff = (0..6)
                .map(|l| {
                    let (a, b) = (mine_feet.feet_m[l], f.feet_m[l]);
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                })
                .fold(0.0, f64::max);
            worst_foot = worst_foot.max(foot_diff);
            if diff > tick_tol || floor_diff > floor_tol || foot_diff > foot_tol {
                eprintln!(
                    "seq {} (balancing): {diff} ticks apart (tolerance {tick_tol}), floor estimates {:.3} deg ({:.3}), feet {:.2} mm ({:.2})\nin-process {:?}\nrecorded   {:?}",
                    f.header.seq,
                    floor_diff.to_degrees(),
                    floor_tol.to_degrees(),
                    foot_diff * 1e3,
                    foot_tol * 1e3,
                    mine.goal_ticks,
                    rec.goal_ticks
                );
                over += 1;
            }
        } else {
            assert!(
                same_joints(&mine, rec),
                "seq {} (not balancing): in-process {mine:?}\nrecorded {rec:?}",
                f.header.seq
            );
            exact += 1;
        }
    }
    assert_eq!(next_event, events.len(), "every floor event was applied");
    eprintln!(
        "chain: {exact} joint targets equal bit for bit outside balancing; {balance_ticks} balancing ticks at most {worst} servo ticks apart (tolerance {tol_lo}-{tol_hi} ticks from the IMU ages, up to {:.1} ms), floor estimates at most {:.3} deg apart, feet at most {:.2} mm",
        ages.iter().copied().max().unwrap_or(0) as f64 / 1e6,
        worst_floor.to_degrees(),
        worst_foot * 1e3
    );
    // The scenario-clock view, as figures: when each segment's command reached the gait.
    let scenario = Scenario::load(smoke_path()).expect("smoke.toml");
    let Some(j0) = cmds.iter().position(|c| c.flags & motion_flags::STOP == 0) else {
        panic!("no scenario command reached the gait");
    };
    for i in 1..scenario.segments.len() {
        let start = scenario.segment_start_s(i).expect("segment");
        let want = scenario.command_at(start);
        let k = (0..)
            .find(|k| scenario.segment_index_at(f64::from(*k) * 0.02) == Some(i))
            .map_or(0, i64::from);
        if let Some(j) = cmds[j0..].iter().position(|c| {
            c.velocity_m_s == want.velocity_m_s
                && c.yaw_rate_rad_s == want.yaw_rate_rad_s
                && c.mode == want.mode
        }) {
            eprintln!(
                "segment {i} at {start:.2} s: reached the gait {:+} ticks from the scenario's clock",
                j as i64 - k
            );
        }
    }
    // The figure the tolerances stand on: how fast the body turned while balancing.
    let truth: Vec<(u64, [f64; 3])> = r
        .recording
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::BodyTruth(t) => Some(((t.sim_time_s * 1e9) as u64, t.rpy_rad)),
            _ => None,
        })
        .collect();
    let peak_rate = truth
        .windows(2)
        .filter(|w| w[1].0 > w[0].0 + 5_000_000)
        .map(|w| {
            let dt = (w[1].0 - w[0].0) as f64 / 1e9;
            ((w[1].1[0] - w[0].1[0])
                .abs()
                .max((w[1].1[1] - w[0].1[1]).abs())
                / dt)
                .to_degrees()
        })
        .fold(0.0, f64::max);
    eprintln!("peak body roll/pitch rate in the run: {peak_rate:.1} deg/s");
    assert_eq!(over, 0, "balancing ticks beyond the tolerance");
}
