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
//! - The whole in-process chain (gait + IK + the simulated plant in lockstep, the harness's
//!   closed loop with its own IMU), driven by that command sequence: the joint targets equal the
//!   recorded ones exactly while no balancing mode reads the IMU; while balancing they differ by
//!   at most `BALANCE_TOLERANCE_TICKS`, because the plant process runs on its own 100 Hz clock and
//!   the gait reads its newest sample (0-20 ms old, with its own noise draw), the harness's plant
//!   the sample at exactly the tick.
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

/// While balancing, the in-process joint targets may differ from the recorded ones by this many
/// servo ticks (one tick = 0.29 degrees); see the module doc for why.
const BALANCE_TOLERANCE_TICKS: i32 = 3;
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
        assert_eq!(w[1].header.seq, w[0].header.seq + 1, "foot targets lost in the recording");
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
            AnyMessage::MotionCommand(c) => Some((hexapod_types::time::carried_origin(&c.header), c)),
            _ => None,
        })
        .collect();
    feet.iter()
        .map(|f| {
            if f.header.origin_ns == 0 {
                return stop_from(&MotionCommand::default());
            }
            let c = by_origin.get(&f.header.origin_ns).unwrap_or_else(|| {
                panic!("foot targets seq {} carry origin {} of no recorded command", f.header.seq, f.header.origin_ns)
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
/// newest one first, then the one before; none when the newest is too old.
fn imu_candidates(imu: &[ImuSample], stamp: u64) -> Vec<Option<ImuSample>> {
    let n = imu.partition_point(|s| s.header.stamp_ns <= stamp);
    let mut out: Vec<Option<ImuSample>> = imu[..n]
        .iter()
        .rev()
        .take(2)
        .filter(|s| stamp.saturating_sub(s.header.stamp_ns) <= IMU_TIMEOUT_NS)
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
    a.angles_rad.iter().zip(&b.angles_rad).all(|(x, y)| x.to_bits() == y.to_bits())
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
        assert!(same_joints(&mine, rec), "seq {}: library {mine:?}\nrecorded {rec:?}", f.header.seq);
        assert_eq!(rec.header.origin_ns, f.header.origin_ns, "the origin is carried");
    }
    eprintln!("IK: {} of {} joint targets equal, bit for bit", feet.len(), feet.len());
}

#[test]
fn gait_library_gives_every_recorded_foot_target_exactly() {
    let r = run();
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    contiguous(&feet);
    let cmds = commands_seen(&r.recording, &feet);
    let imu = imu_samples(&r.recording);
    let mut gait = Gait::new(&desc, GaitConfig::at_rate(50.0)).expect("gait");
    pre_roll(&mut gait, &feet);
    let (mut older_imu, mut balancing) = (0usize, 0usize);
    for (f, cmd) in feet.iter().zip(&cmds) {
        let want = without_header(*f);
        let mut hit = None;
        for (i, cand) in imu_candidates(&imu, f.header.stamp_ns).iter().enumerate() {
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
            let mine = gait.clone().step(cmd, imu_candidates(&imu, f.header.stamp_ns)[0].as_ref());
            panic!("seq {}: the library gives\n{mine:?}\nthe process gave\n{want:?}\nfor {cmd:?}", f.header.seq);
        };
        if matches!(g.mode(), GaitMode::BalanceStand | GaitMode::BalanceWalk) {
            balancing += 1;
        }
        older_imu += usize::from(i > 0);
        gait = g;
    }
    eprintln!(
        "gait: {} of {} foot targets equal exactly; {balancing} balancing ticks, {older_imu} of them with the IMU sample before the newest",
        feet.len(),
        feet.len()
    );
    assert!(balancing >= 50, "the smoke scenario balances for 2 s ({balancing} ticks)");
}

#[test]
fn in_process_chain_gives_the_recorded_joint_targets() {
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
    let mut next_event = 0;
    let (mut exact, mut balance_ticks, mut worst) = (0usize, 0usize, 0i32);
    for (f, cmd) in feet.iter().zip(&cmds) {
        while let Some(e) = events.get(next_event).filter(|e| e.header.stamp_ns < f.header.stamp_ns) {
            lp.plant_mut().control(e);
            next_event += 1;
        }
        let (_, mine, _) = lp.step(cmd);
        let rec = &joints[&f.header.seq];
        let diff = mine
            .goal_ticks
            .iter()
            .zip(&rec.goal_ticks)
            .map(|(a, b)| (i32::from(*a) - i32::from(*b)).abs())
            .max()
            .unwrap_or(0);
        let balancing = f.mode == GaitMode::BalanceStand as u8 || f.mode == GaitMode::BalanceWalk as u8;
        if balancing {
            balance_ticks += 1;
            worst = worst.max(diff);
            assert!(
                diff <= BALANCE_TOLERANCE_TICKS,
                "seq {} (balancing): {diff} ticks apart\nin-process {:?}\nrecorded   {:?}",
                f.header.seq,
                mine.goal_ticks,
                rec.goal_ticks
            );
        } else {
            assert!(same_joints(&mine, rec), "seq {} (not balancing): in-process {mine:?}\nrecorded {rec:?}", f.header.seq);
            exact += 1;
        }
    }
    assert_eq!(next_event, events.len(), "every floor event was applied");
    eprintln!(
        "chain: {exact} joint targets equal bit for bit outside balancing; {balance_ticks} balancing ticks at most {worst} servo ticks apart (tolerance {BALANCE_TOLERANCE_TICKS})"
    );
    // The scenario-clock view, as figures: when each segment's command reached the gait.
    let scenario = Scenario::load(smoke_path()).expect("smoke.toml");
    let Some(j0) = cmds.iter().position(|c| c.flags & motion_flags::STOP == 0) else {
        panic!("no scenario command reached the gait");
    };
    for i in 1..scenario.segments.len() {
        let start = scenario.segment_start_s(i).expect("segment");
        let want = scenario.command_at(start);
        let k = (start / 0.02).ceil() as i64;
        if let Some(j) = cmds[j0..].iter().position(|c| {
            c.velocity_m_s == want.velocity_m_s && c.yaw_rate_rad_s == want.yaw_rate_rad_s && c.mode == want.mode
        }) {
            eprintln!("segment {i} at {start:.2} s: reached the gait {:+} ticks from the scenario's clock", j as i64 - k);
        }
    }
}
