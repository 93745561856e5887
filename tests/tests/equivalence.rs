//! The thesis's processor-in-the-loop check (Figure 4.11) for our stack: for the same scenario,
//! the multi-process run (`hexapod-launch launch/sim.toml`, real time, iceoryx2) and the
//! libraries run in this process give the same foot and joint targets, sample for sample.
//!
//! Real-time processes see a command change on whichever control tick comes after it arrives,
//! and the IMU sample that happened to be newest, so the in-process run cannot simply replay the
//! scenario's clock and expect equal ticks. The check is made where it can be exact:
//! - IK: every recorded FootTargets through `hexapod_ik`'s process core equals the recorded JointTargets of the
//!   same seq, bit for bit (the recording's JSON floats read back exactly).
//! - Gait: each recorded FootTargets carries the origin stamp of the command it was computed
//!   from, so the commands the gait process received are known tick by tick. The replay hands
//!   them, the IMU samples, the servo states and the ticks to the very core the process runs
//!   ([`hexapod_gait::GaitCore`]) as events, stamped with the recording's times (a message's
//!   publish stamp as its arrival, a foot target's stamp as its tick), so the core's own
//!   stale-command, IMU-age and origin rules decide what the library computes: nothing of them is
//!   copied here. It gives the recorded foot targets and their origins exactly. The gait's
//!   closed loop stands on the servo states and the IMU sample it took in at each tick; its
//!   published estimate (`hexapod/gait/odometry`, one per foot target, the same seq) names them
//!   by their stamps, so the replay hands the core exactly those (servo states that arrived
//!   while the tick ran wait for the next one). Without an estimate (a recording from before
//!   it) the replay gives the newest sample published before the tick and, when that does not
//!   reproduce the output (it arrived in the same instant as the tick and was read after it),
//!   the one before; the balancing modes try older ones too. The estimate also carries the
//!   tick's own time (`tick_ns`), at which the core judged every age (the command's, the IMU
//!   sample's, the ik's answers); the targets' publish stamp is later by the tick's work, which
//!   under load decided a hold, and changed the closed loop's last bits.
//! - The in-process chain (the harness's `ClosedLoop`: the same gait core, IK and the plant in
//!   lockstep) on those recorded input events: every joint target equal to the recorded one, bit
//!   for bit.
//! - The harness's closed loop with its own plant's IMU, on the command sequence the core ran
//!   (the recorded commands after its stale-command rule), pausing where the process's gait
//!   held (an ik answer late on a loaded machine paused it a period), against a second run of
//!   the set with
//!   the gait open-loop (`--no-closed-loop`): the
//!   joint targets equal the recorded ones exactly while no balancing mode reads the IMU. (With
//!   the gait's closed loop on, what the plant measures feeds back into the targets, and the
//!   process plant's readings come on its own 100 Hz clock while the harness's come at the
//!   ticks: the first three checks show the closed loop itself reproduced exactly.) While
//!   balancing, the harness's plant gives the gait the attitude of exactly the tick, the plant
//!   process its newest sample on its own 100 Hz clock: as old as measured in the run (typically
//!   up to 20 ms, more on a loaded machine), plus up to one period for the plant process
//!   applying the joints late, plus one for its own 100 Hz steps running late on a loaded
//!   machine (nothing in the recording says when a step ran). Right after a floor step the body turns at hundreds of degrees
//!   per second for a moment, far faster than the floor estimate may follow (its rate limit,
//!   0.5 rad/s = 0.57 degrees per period), so each period of offset is one rate-limited step of
//!   the estimate. The tolerance at each tick is that many steps, from the oldest sample of the
//!   last 0.5 s (five time constants of the balance loop), on the floor estimate (three steps at
//!   the usual 20 ms age: 1.72 degrees), that angle times the farthest foot's distance from the
//!   body's centre on the feet (about 10 mm), and that distance over the shorter of femur and
//!   tibia on the joints (about 31 ticks). Measured over seven runs: 0.11-0.57 degrees,
//!   0.7-3.8 mm, 2-10 ticks; once, in a CI run on 2026-12-21, 1.18 degrees, 6.0 mm and 16 ticks,
//!   past the two steps the bound had before the plant's own lateness was counted.
//!
//! The scenario-clock view is printed as figures: how many control ticks late (or early) each
//! segment change reached the gait compared with the scenario's own times.

use std::collections::BTreeMap;
use std::sync::OnceLock;
use std::time::Duration;

use hexapod_gait::{Event, Gait, GaitConfig, GaitCore, IMU_TIMEOUT_NS};
use hexapod_ik::{IkCore, IkOptions};
use hexapod_recorder::{AnyMessage, Recording};
use hexapod_remote::scenario::Scenario;
use hexapod_tests::sim_run::{SimRun, run_sim, run_sim_args, workspace_root};
use hexapod_tests::{ClosedLoop, HarnessConfig};
use hexapod_types::{
    FootTargets, GaitMode, Header, ImuSample, JointTargets, MotionCommand, Odometry,
    RobotDescription, ServoStates, SimControl, feet_flags, motion_flags, odometry_flags,
};

fn smoke_path() -> std::path::PathBuf {
    workspace_root().join("launch/scenarios/smoke.toml")
}

/// One launcher run at a time: the sets run in real time, and two at once on a small machine
/// starve each other's processes (a late ik is a hold of the gait, which a replay at the
/// targets' publish stamps may not see).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn run() -> &'static SimRun {
    static RUN: OnceLock<Result<SimRun, String>> = OnceLock::new();
    checked(RUN.get_or_init(|| {
        let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        run_sim(&smoke_path(), "equiv", 30.0, Duration::from_secs(150))
            .map_err(|e| format!("{e:#}"))
    }))
}

/// The same set with the gait open-loop (`hexapod-gait --no-closed-loop`): the harness's own
/// plant can reproduce the processes exactly only where nothing it measures feeds back into the
/// targets (the process plant's readings come on its own 100 Hz clock, the harness's at the
/// ticks), so the closed-loop-harness comparison runs on this one.
fn run_open_loop() -> &'static SimRun {
    static RUN: OnceLock<Result<SimRun, String>> = OnceLock::new();
    checked(RUN.get_or_init(|| {
        let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        run_sim_args(
            &smoke_path(),
            "equivopen",
            30.0,
            Duration::from_secs(150),
            &["--set", "gait.args=--rate 50 --no-closed-loop"],
        )
        .map_err(|e| format!("{e:#}"))
    }))
}

fn checked(run: &Result<SimRun, String>) -> &SimRun {
    match run {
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

/// The command each recorded tick was computed from, found by the origin its output carries
/// (`None` before any command reached the gait: its output then carries origin 0). Whether the
/// gait ran it or a stop of it is the core's decision, not this function's.
fn commands_received(rec: &Recording, feet: &[FootTargets]) -> Vec<Option<MotionCommand>> {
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
                return None;
            }
            let c = by_origin.get(&f.header.origin_ns).unwrap_or_else(|| {
                panic!(
                    "foot targets seq {} carry origin {} of no recorded command",
                    f.header.seq, f.header.origin_ns
                )
            });
            Some(*c)
        })
        .collect()
}

/// The recorded servo states, by publish stamp (the gait takes them as they arrive: its start
/// and its hold while they are silent are its core's rules).
/// The publish stamps of the ik's joint targets, in order.
fn joint_stamps(rec: &Recording) -> Vec<u64> {
    let mut v: Vec<u64> = rec
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::JointTargets(j) => Some(j.header.stamp_ns),
            _ => None,
        })
        .collect();
    v.sort_unstable();
    v
}

/// The gait's published estimates by seq (one per foot target, published right after it, so
/// the same seq: both publishers count the same ticks).
fn odometry(rec: &Recording) -> BTreeMap<u64, Odometry> {
    rec.messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::Odometry(o) => Some((o.header.seq, o)),
            _ => None,
        })
        .collect()
}

/// Whether the gait process ran its closed loop (its estimates say so).
fn ran_closed_loop(rec: &Recording) -> bool {
    odometry(rec)
        .values()
        .any(|o| o.flags & odometry_flags::CLOSED_LOOP != 0)
}

fn servo_states(rec: &Recording) -> Vec<ServoStates> {
    let mut v: Vec<ServoStates> = rec
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::ServoStates(s) => Some(s),
            _ => None,
        })
        .collect();
    v.sort_by_key(|s| s.header.stamp_ns);
    v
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
/// newest one first, then older ones back to the core's age limit (its loop may be descheduled
/// between reading the IMU and publishing, more so on a loaded machine; an older one the core
/// would not use), and none (no new sample: the core keeps what it had).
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
/// without a command. Their times, one period apart before the first recorded tick, matter to
/// no rule (no command or sample is waiting to age).
fn pre_roll_ticks(feet: &[FootTargets], period_ns: u64) -> Vec<u64> {
    let Some(f) = feet.first() else {
        return Vec::new();
    };
    (1..f.header.seq)
        .map(|k| {
            f.header
                .stamp_ns
                .saturating_sub((f.header.seq - k) * period_ns)
        })
        .collect()
}

#[test]
fn ik_library_gives_every_recorded_joint_target_exactly() {
    let r = run();
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    let joints = joints(&r.recording);
    contiguous(&feet);
    assert!(feet.len() >= 400, "{} foot targets", feet.len());
    // The IK process's own core, fed each recorded FootTargets as the process was.
    let mut ik = IkCore::new(&desc, IkOptions::default()).expect("default IK options");
    for f in &feet {
        let mine = ik.on_feet(f, f.header.stamp_ns).joints;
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

/// What replaying the gait process's inputs through its core gave.
struct GaitReplay {
    /// Per recorded tick, the input events that reproduced the process's output (a command that
    /// arrived since the previous tick, an IMU sample), to hand to the tick at its stamp.
    inputs: Vec<Vec<Event>>,
    /// Per recorded tick, the IMU sample the core used (young enough at the tick).
    imu_used: Vec<Option<ImuSample>>,
    /// Per recorded tick, the command the core ran (the received one, or its stale stop).
    commands: Vec<MotionCommand>,
    /// Ticks before the first recorded one, at these times, with no input.
    pre_roll: Vec<u64>,
    /// Ticks in a balancing mode (the only ones that read the IMU).
    balancing: usize,
    /// Ticks where the newest sample did not reproduce the output and an older one did.
    older_imu: usize,
    /// The oldest sample used, counted back from the newest (0 = the newest).
    deepest: usize,
    /// Ticks the core ran as a stop because no command had come or the last one was stale.
    stale_ticks: u64,
    /// Per recorded tick, its time (the estimate's, else the targets' publish stamp).
    ticks_ns: Vec<u64>,
}

/// Replays the recorded command and IMU streams through the gait process's core as the process
/// received them; the first tick whose output (targets or origin) differs is an error.
fn replay_gait(
    desc: &RobotDescription,
    rec: &Recording,
    feet: &[FootTargets],
) -> Result<GaitReplay, String> {
    let received = commands_received(rec, feet);
    let imu = imu_samples(rec);
    let servos = servo_states(rec);
    let mut servos_fed = 0;
    let joints = joint_stamps(rec);
    let mut joints_fed = 0;
    // the estimates say which servo states and IMU sample each tick took in (its closed loop
    // stands on them), and whether the process ran the closed loop at all
    let estimates = odometry(rec);
    let mut imu_taken = 0u64;
    let mut config = GaitConfig::at_rate(50.0);
    config.closed_loop.enabled = ran_closed_loop(rec);
    let gait = Gait::new(desc, config).map_err(|e| e.to_string())?;
    let mut core = GaitCore::new(gait);
    let pre_roll = pre_roll_ticks(feet, core.period_ns());
    for &t in &pre_roll {
        core.on_tick(t);
    }
    let mut out = GaitReplay {
        inputs: Vec::with_capacity(feet.len()),
        imu_used: Vec::with_capacity(feet.len()),
        commands: Vec::with_capacity(feet.len()),
        pre_roll,
        balancing: 0,
        older_imu: 0,
        deepest: 0,
        stale_ticks: 0,
        ticks_ns: Vec::with_capacity(feet.len()),
    };
    let mut last_command: Option<MotionCommand> = None;
    for (f, cmd) in feet.iter().zip(&received) {
        let want = without_header(*f);
        let estimate = estimates.get(&f.header.seq);
        // the tick's own time when its estimate says it (every age rule was judged at it), else
        // the targets' publish stamp
        let now_ns = estimate.map_or(f.header.stamp_ns, |o| o.tick_ns);
        // a command the gait had not received before this tick arrived at its publish stamp
        let command = cmd
            .filter(|c| last_command != Some(*c))
            .map(|c| Event::Command {
                command: c,
                received_ns: c.header.stamp_ns,
            });
        // the servo states published since the previous tick, as they arrived: up to the ones
        // the tick's estimate took in (later ones came while the tick ran), even when those were
        // stamped a few microseconds after the tick's own time (read after it, in the same poll:
        // seen once in a full test run, 50 us late)
        let upto = estimate.map_or(now_ns, |o| o.servo_stamp_ns);
        let n = servos.partition_point(|s| s.header.stamp_ns <= upto);
        let states: Vec<Event> = servos[servos_fed.min(n)..n]
            .iter()
            .map(|s| Event::ServoStates {
                states: *s,
                received_ns: s.header.stamp_ns,
            })
            .collect();
        servos_fed = n;
        // the ik's answers the process found at this tick (it looks only at ticks): its estimate
        // says whether it found any (an answer stamped just before the tick may reach the queue
        // after it on a loaded machine), else those published before the tick
        let n = joints.partition_point(|t| *t < now_ns);
        let found = estimate.map_or(n > joints_fed, |o| {
            o.flags & odometry_flags::IK_ANSWERED != 0
        });
        let answered = found.then_some(Event::Joints {
            received_ns: now_ns,
        });
        joints_fed = n;
        // the IMU sample the estimate took in first (a new one when its stamp moved on, else
        // none new), then the newest ones back to the age limit
        let cands = match estimate {
            // exactly the sample the estimate names (a new one when its stamp moved on)
            Some(o) => {
                let taken = if o.imu_stamp_ns != imu_taken {
                    imu.iter()
                        .find(|s| s.header.stamp_ns == o.imu_stamp_ns)
                        .copied()
                } else {
                    None
                };
                imu_taken = o.imu_stamp_ns;
                vec![taken]
            }
            None => imu_candidates(&imu, now_ns),
        };
        let mut hit = None;
        for (i, cand) in cands.iter().enumerate() {
            let events: Vec<Event> = states
                .iter()
                .copied()
                .chain(command)
                .chain(cand.map(|s| Event::Imu {
                    sample: s,
                    received_ns: s.header.stamp_ns,
                }))
                .chain(answered)
                .collect();
            let mut c = core.clone();
            for e in &events {
                c.handle(*e);
            }
            let ran = c.effective_command(now_ns).0;
            let used = c.usable_imu(now_ns);
            let (p, _) = c.on_tick(now_ns);
            if p.targets == want && p.origin_ns == f.header.origin_ns {
                hit = Some((i, c, events, ran, used));
                break;
            }
            // outside the balancing modes only the closed loop reads the IMU, and the estimate
            // said which sample: one try is the answer
            if !matches!(
                c.gait().mode(),
                GaitMode::BalanceStand | GaitMode::BalanceWalk
            ) {
                break;
            }
        }
        let Some((i, c, events, ran, used)) = hit else {
            let mut c = core.clone();
            let first = cands.first().copied().flatten();
            states
                .iter()
                .copied()
                .chain(command)
                .chain(first.map(|s| Event::Imu {
                    sample: s,
                    received_ns: s.header.stamp_ns,
                }))
                .chain(answered)
                .for_each(|e| {
                    c.handle(e);
                });
            let ran = c.effective_command(now_ns).0;
            let (p, _) = c.on_tick(now_ns);
            let near = |t: u64| t.abs_diff(now_ns) < 300_000_000;
            let states_near: Vec<i64> = servos
                .iter()
                .map(|s| s.header.stamp_ns)
                .filter(|t| near(*t))
                .map(|t| (t as i64 - now_ns as i64) / 1000)
                .collect();
            let joints_near: Vec<i64> = joints
                .iter()
                .copied()
                .filter(|t| near(*t))
                .map(|t| (t as i64 - now_ns as i64) / 1000)
                .collect();
            return Err(format!(
                "seq {}: the library gives\n{:?} (origin {})\nthe process gave\n{want:?} (origin {})\nfor {ran:?}\nestimate {:?}\nprevious estimate {:?}\nservo states (us from the tick) {states_near:?}\njoints {joints_near:?}",
                f.header.seq,
                p.targets,
                p.origin_ns,
                f.header.origin_ns,
                estimate,
                estimates.get(&(f.header.seq - 1))
            ));
        };
        if matches!(
            c.gait().mode(),
            GaitMode::BalanceStand | GaitMode::BalanceWalk
        ) {
            out.balancing += 1;
        }
        out.older_imu += usize::from(i > 0);
        out.deepest = out.deepest.max(i);
        out.inputs.push(events);
        out.ticks_ns.push(now_ns);
        out.imu_used.push(used);
        out.commands.push(ran);
        last_command = *cmd;
        core = c;
    }
    out.stale_ticks = core.stats().stale_ticks;
    Ok(out)
}

#[test]
fn gait_library_gives_every_recorded_foot_target_exactly() {
    let r = run();
    assert!(
        ran_closed_loop(&r.recording),
        "the gait ran its closed loop"
    );
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    contiguous(&feet);
    let replay = replay_gait(&desc, &r.recording, &feet).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "gait (closed loop): {} of {} foot targets and origins equal exactly; {} balancing ticks, {} of them with an IMU sample older than the newest (at most {} back); {} ticks stopped by the core's stale-command rule or before any command",
        feet.len(),
        feet.len(),
        replay.balancing,
        replay.older_imu,
        replay.deepest,
        replay.stale_ticks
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
    let closed_loop = ran_closed_loop(&r.recording);
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    contiguous(&feet);
    let joints = joints(&r.recording);
    let replay = replay_gait(&desc, &r.recording, &feet).unwrap_or_else(|e| panic!("{e}"));
    let mut lp =
        ClosedLoop::new(&desc, &HarnessConfig::with_closed_loop(closed_loop)).expect("loop");
    for &t in &replay.pre_roll {
        lp.tick_with([], t);
    }
    for ((f, inputs), now_ns) in feet.iter().zip(&replay.inputs).zip(&replay.ticks_ns) {
        let (mine_feet, mine, _) = lp.tick_with(inputs.iter().copied(), *now_ns);
        assert_eq!(
            mine_feet.header.origin_ns, f.header.origin_ns,
            "the origin is carried"
        );
        let rec = &joints[&f.header.seq];
        assert!(
            same_joints(&mine, rec),
            "seq {} (closed loop {closed_loop}): in-process {mine:?}\nrecorded {rec:?}",
            f.header.seq
        );
    }
    eprintln!(
        "chain on recorded inputs (closed loop {closed_loop}): {} of {} joint targets equal bit for bit",
        feet.len(),
        feet.len()
    );
}

#[test]
fn in_process_closed_loop_gives_the_recorded_joint_targets_within_tolerance() {
    let r = run_open_loop();
    assert!(!ran_closed_loop(&r.recording), "the gait ran open-loop");
    let desc = RobotDescription::phantomx();
    let feet = feet(&r.recording);
    contiguous(&feet);
    let joints = joints(&r.recording);
    let replay = replay_gait(&desc, &r.recording, &feet).unwrap_or_else(|e| panic!("{e}"));
    let cmds = &replay.commands;
    let events: Vec<SimControl> = r
        .recording
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::SimControl(c) => Some(c),
            _ => None,
        })
        .collect();
    let mut lp = ClosedLoop::new(&desc, &HarnessConfig::with_closed_loop(false)).expect("loop");
    for _ in &replay.pre_roll {
        lp.step(&MotionCommand::stop());
    }
    // The tolerances, from the floor estimate's rate limit. The harness's plant gives the
    // attitude of exactly the tick; the process's sample was as old as measured here (plus up to
    // one period for the plant process applying the joints late and one for its own steps running
    // late), and each period of offset is at
    // most one rate-limited step of the floor estimate. The balance loop (gain 0.2 per period)
    // forgets an offset with a time constant of about five periods, so each tick takes the
    // oldest sample of the last `AGE_WINDOW` ticks (five time constants). A floor estimate that
    // differs by `floor_tol` tilts a foot at `lever` from the body's centre by
    // `lever * floor_tol`, which turns a joint by at most that over the shorter of femur and tibia.
    const AGE_WINDOW: usize = 25;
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
        // the sample's age, one period for the joints applied late, one for the plant's own
        // steps running late
        let periods = 2.0 + (age as f64 / period_ns).ceil();
        let floor = periods * cfg.max_floor_rate_rad_s / cfg.rate_hz;
        let foot = lever * floor;
        (floor, foot, (foot / segment / tick_rad).ceil() as i32)
    };
    let (mut tol_lo, mut tol_hi) = (i32::MAX, 0i32);
    let mut next_event = 0;
    let (mut exact, mut balance_ticks, mut worst) = (0usize, 0usize, 0i32);
    let (mut worst_floor, mut worst_foot, mut over) = (0.0f64, 0.0f64, 0usize);
    for (k, (f, cmd)) in feet.iter().zip(cmds).enumerate() {
        while let Some(e) = events
            .get(next_event)
            .filter(|e| e.header.stamp_ns < f.header.stamp_ns)
        {
            lp.plant_mut().control(e);
            next_event += 1;
        }
        // a tick the process's gait held (its ik's answer late on a loaded machine) is held here
        // too; whether a missing answer held depends on how late the tick itself was, which the
        // harness's exact periods do not repeat
        let held = f.flags & feet_flags::HOLDING != 0;
        let (mine_feet, mine, _) = lp.step_answered(cmd, !held);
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
