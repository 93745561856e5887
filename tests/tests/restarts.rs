//! Restarts through the real launcher (issue 14): a recorder killed with SIGKILL mid-run is
//! restarted, writes `run-1.mcap`, and the run's summary covers both files and names the gap;
//! gait, ik, sim-plant and servo-bus killed mid-walk are restarted and take the robot up where it
//! is, with no jump of the goals or of the body.

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use std::time::Duration;

use hexapod_tests::sim_run::pids_of;
use hexapod_tests::sim_run::{run_set_with, run_sim_with, workspace_root};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

#[test]
fn a_killed_recorder_is_restarted_and_the_summary_tells_both_files_and_the_gap() {
    let scenario = workspace_root().join("launch/scenarios/smoke.toml");
    let mut killed = None;
    let run = run_sim_with(
        &scenario,
        "reckill",
        12.0,
        Duration::from_secs(90),
        |elapsed, domain| {
            if killed.is_none() && elapsed > Duration::from_secs(4) {
                let pids = pids_of("hexapod-record", domain);
                if let [pid] = pids[..] {
                    kill(Pid::from_raw(pid), Signal::SIGKILL).expect("SIGKILL the recorder");
                    killed = Some(pid);
                }
            }
        },
    )
    .expect("the sim set runs");
    assert!(
        killed.is_some(),
        "no recorder found to kill:\n{}",
        run.output
    );
    assert!(
        run.run_dir.join("run-1.mcap").is_file(),
        "the restarted recorder wrote no run-1.mcap:\n{}",
        run.output
    );
    let summary = run.summary_txt.expect("summary.txt");
    assert!(
        summary.contains("2 files, 1 gaps"),
        "the summary does not cover both files:\n{summary}"
    );
    // "gap 1.10 s (3.7 s to 4.8 s)" and "4.6 s  record: killed by SIGKILL; restarted 0.12 s later".
    let numbers = |line: &str| -> Vec<f64> {
        line.split(|c: char| !(c.is_ascii_digit() || c == '.'))
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    let gap = summary
        .lines()
        .find(|l| l.trim().starts_with("gap "))
        .map(numbers)
        .expect("a gap line");
    let restart = summary
        .lines()
        .find(|l| l.contains("record: killed by SIGKILL; restarted"))
        .map(numbers)
        .expect("the recorder's restart in the summary");
    let (Some(&[gap_s, from_s, to_s]), Some(&[death_s, delay_s])) =
        (gap.get(..3), restart.get(..2))
    else {
        panic!("unreadable gap or restart lines:\n{summary}");
    };
    // The gap is the kill's: the first file ends before the death was seen and the second starts
    // after the restart. What the first file lost is at most two flush intervals (0.5 s each: one
    // in the loop, one handing the chunk over) plus the launcher's noticing; what the second misses
    // is the new recorder's start. Bounds for a loaded 2-core machine, still well inside a run
    // that recorded nothing for seconds or joined the wrong files.
    assert!(
        gap_s > 0.0 && (to_s - from_s - gap_s).abs() < 0.1,
        "gap {gap_s} s is not its own span:\n{summary}"
    );
    assert!(
        from_s <= death_s + 0.05 && death_s - from_s < 1.5,
        "the first file ends at {from_s} s, the recorder died at {death_s} s:\n{summary}"
    );
    assert!(
        to_s + 0.05 >= death_s + delay_s && to_s - (death_s + delay_s) < 1.0,
        "the second file starts at {to_s} s, the recorder restarted at {} s:\n{summary}",
        death_s + delay_s
    );
}

/// Which goals a test watches.
#[derive(Clone, Copy, Debug)]
enum Goals {
    /// The ik's `hexapod/ik/joints`: the servos' goals where the plant applies them directly
    /// (the services face).
    Ik,
    /// The ik's targets the servos received: those published while servo states came (a plant
    /// that is down applies none; the ones it missed are no step of the servos).
    Applied,
    /// The goals the servos hold, as their states report them (`ServoStates::goal_ticks`: what
    /// the servo-bus wrote, the plant's goal registers). A restarted bus catches up to the
    /// targets that moved while it was down (a swing goes on for the 100 ms the gait takes to
    /// see the states stop: 70 ticks once): the targets step across its silence, the servos do
    /// not.
    Written,
}

/// The largest step per period of any servo goal in `goals`, over the messages whose stamp is
/// in `from_ns..to_ns`. A servo without torque (an overload's alarm shutdown) or offline (silent:
/// no write reaches it) is no step: it holds nothing or receives nothing, and it comes back
/// with the goal at where it is.
fn largest_goal_step(
    recording: &hexapod_recorder::Recording,
    goals: Goals,
    from_ns: u64,
    to_ns: u64,
) -> u16 {
    let states: Vec<hexapod_types::ServoStates> = recording
        .messages
        .iter()
        .filter_map(|m| match m.message {
            hexapod_recorder::AnyMessage::ServoStates(s) => Some(s),
            _ => None,
        })
        .collect();
    // whether servo `j` had torque and answered by the last states before `t`
    let torque = |t: u64, j: usize| {
        let i = states.partition_point(|s| s.header.stamp_ns <= t);
        i == 0 || states[i - 1].torque_enabled[j] & states[i - 1].online[j] != 0
    };
    let series: Vec<(u64, [u16; 18])> = match goals {
        Goals::Ik | Goals::Applied => {
            // The servo states' silences: from the last states before a gap of over 100 ms to
            // the first after it (a plant or bus down).
            let silences: Vec<(u64, u64)> = states
                .windows(2)
                .filter(|w| w[1].header.stamp_ns - w[0].header.stamp_ns > 100_000_000)
                .map(|w| (w[0].header.stamp_ns, w[1].header.stamp_ns))
                .collect();
            let applied = |t: u64| !silences.iter().any(|(a, b)| (*a..*b).contains(&t));
            recording
                .messages
                .iter()
                .filter_map(|m| match m.message {
                    hexapod_recorder::AnyMessage::JointTargets(j)
                        if matches!(goals, Goals::Ik) || applied(j.header.stamp_ns) =>
                    {
                        Some((j.header.stamp_ns, j.goal_ticks))
                    }
                    _ => None,
                })
                .collect()
        }
        Goals::Written => states
            .iter()
            .map(|s| (s.header.stamp_ns, s.goal_ticks))
            .collect(),
    };
    // A gait tick is one period of motion however late: per message. The goals written are
    // bounded by the servos' speed over the time between writes, so a cycle late on a loaded
    // host steps them further: those are per 20 ms period, up to 100 ms apart (a silence,
    // across a restart, is the step it is).
    const PERIOD_NS: u64 = 20_000_000;
    let per_period = |step: u16, dt_ns: u64| match goals {
        Goals::Written if dt_ns > PERIOD_NS && dt_ns <= 5 * PERIOD_NS => {
            u16::try_from((u64::from(step) * PERIOD_NS).div_ceil(dt_ns)).unwrap_or(u16::MAX)
        }
        _ => step,
    };
    series
        .windows(2)
        .filter(|w| (from_ns..to_ns).contains(&w[1].0))
        .flat_map(|w| {
            (0..18)
                // the states' goal of a servo that was offline or limp is the last it took:
                // its take-up is no step of what it held
                .filter(|j| {
                    torque(w[1].0, *j) && (!matches!(goals, Goals::Written) || torque(w[0].0, *j))
                })
                .map(|j| per_period(w[0].1[j].abs_diff(w[1].1[j]), w[1].0 - w[0].0))
        })
        .max()
        .unwrap_or(0)
}

/// A scenario that walks straight on at one speed for `walk_s` seconds after a second of standing,
/// so every part of the walk after its start is like every other (the run's largest goal step
/// before the first kill is the clean reference for the windows after each kill).
fn steady_walk(dir: &std::path::Path, tag: &str, walk_s: f64) -> std::path::PathBuf {
    // one file per test: the tests of this file run at once
    let path = dir.join(format!("steady-walk-{}-{tag}.toml", std::process::id()));
    let text = format!(
        "name = \"steady walk\"\n\
         description = \"stand, then walk forward at 0.05 m/s\"\n\
         [[segment]]\nlabel = \"stand\"\nduration_s = 1.0\nmode = \"combined\"\n\
         [[segment]]\nlabel = \"walk\"\nduration_s = {walk_s}\nvelocity_m_s = [0.05, 0.0]\n"
    );
    std::fs::write(&path, text).expect("write the scenario");
    path
}

/// A process to kill mid-walk: its program, when (after the remote's start: the walk starts a
/// second later), and when it was.
struct Kill {
    program: &'static str,
    /// The process's name in the set.
    name: &'static str,
    /// The goals whose steps count after this kill.
    goals: Goals,
    at: Duration,
    done_ns: Option<u64>,
}

impl Kill {
    fn new(program: &'static str, name: &'static str, goals: Goals, at_ms: u64) -> Self {
        Self {
            program,
            name,
            goals,
            at: Duration::from_millis(at_ms),
            done_ns: None,
        }
    }
}

/// Runs `set` on a steady walk of `walk_s`, SIGKILLing each of `kills` at its time.
fn run_killing(
    set: &str,
    tag: &str,
    walk_s: f64,
    kills: &mut [Kill],
) -> hexapod_tests::sim_run::SimRun {
    let scenario = steady_walk(&std::env::temp_dir(), tag, walk_s);
    run_killing_on(set, &scenario, tag, walk_s + 12.0, kills)
}

/// Runs `set` on `scenario` (a file of the temp folder, removed after) for at most `cap_s`,
/// SIGKILLing each of `kills` at its time.
fn run_killing_on(
    set: &str,
    scenario: &std::path::Path,
    tag: &str,
    cap_s: f64,
    kills: &mut [Kill],
) -> hexapod_tests::sim_run::SimRun {
    let mut remote_at = None;
    let run = run_set_with(
        set,
        scenario,
        tag,
        cap_s,
        Duration::from_secs(120),
        |elapsed, domain| {
            // The times count from the remote's start (the scenario's), wherever the set's
            // start-up put it.
            if remote_at.is_none() && !pids_of("hexapod-remote", domain).is_empty() {
                remote_at = Some(elapsed);
            }
            let Some(since) = remote_at.map(|r| elapsed.saturating_sub(r)) else {
                return;
            };
            for k in kills.iter_mut() {
                if k.done_ns.is_none() && since > k.at {
                    let pids = pids_of(k.program, domain);
                    if let [pid] = pids[..] {
                        kill(Pid::from_raw(pid), Signal::SIGKILL).expect("SIGKILL");
                        k.done_ns = Some(hexapod_types::time::monotonic_ns());
                    }
                }
            }
        },
    );
    let _ = std::fs::remove_file(scenario);
    let run = run.expect("the set runs");
    for k in kills.iter() {
        assert!(
            k.done_ns.is_some(),
            "no {} found to kill:\n{}",
            k.program,
            run.output
        );
    }
    run
}

/// The body truth's samples, in the order recorded.
fn truths(recording: &hexapod_recorder::Recording) -> Vec<hexapod_types::BodyTruth> {
    recording
        .messages
        .iter()
        .filter_map(|m| match m.message {
            hexapod_recorder::AnyMessage::BodyTruth(t) => Some(t),
            _ => None,
        })
        .collect()
}

fn distance(a: &hexapod_types::BodyTruth, b: &hexapod_types::BodyTruth) -> f64 {
    (0..3)
        .map(|i| (a.position_m[i] - b.position_m[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Checks the goal steps after each kill against the run's largest before the first, and that
/// the robot never fell.
fn assert_no_jump(run: &hexapod_tests::sim_run::SimRun, kills: &[Kill]) {
    let first = kills.iter().filter_map(|k| k.done_ns).min().expect("kills");
    // A plant's or bus's kill is measured both ways: the targets it received, and the goals
    // its states report (a resumed plant that seeded its speed limit from the present positions
    // pulled its goals back by up to 39 ticks, which no target shows; a bus's catch-up and
    // speed limit smooth a step of the gait's targets, which no goal written shows).
    let measures = kills.iter().flat_map(|k| {
        let also = match k.goals {
            Goals::Applied => Some(Goals::Written),
            Goals::Written => Some(Goals::Applied),
            Goals::Ik => None,
        };
        std::iter::once(k.goals).chain(also).map(move |g| (k, g))
    });
    for (k, goals) in measures {
        let before = largest_goal_step(&run.recording, goals, 0, first);
        assert!(
            before > 5,
            "the robot was not walking before the first kill ({before} ticks)"
        );
        let at = k.done_ns.expect("killed");
        assert!(
            run.output
                .contains(&format!("{}: killed by SIGKILL", k.name)),
            "the launcher did not see the kill of {}:\n{}",
            k.name,
            run.output
        );
        let after = largest_goal_step(&run.recording, goals, at, at + 3_000_000_000);
        eprintln!(
            "{}: largest goal step ({goals:?}) {after} ticks within 3 s of the kill ({before} before)",
            k.program
        );
        assert!(after > 0, "no joint targets after {} restarted", k.program);
        assert!(
            after <= before + 5,
            "after {} was killed the goals jumped by {after} ticks (the run's largest before: {before})",
            k.program
        );
    }
    let fell =
        run.recording.messages.iter().any(
            |m| matches!(m.message, hexapod_recorder::AnyMessage::BodyTruth(t) if t.fallen != 0),
        );
    assert!(!fell, "the robot fell");
}

/// The chain of the default set, each process SIGKILLed mid-walk in turn (gait, ik, then the
/// plant), 3.5 s apart: each is restarted by the launcher and takes up the robot where it is (no
/// goal step beyond the run's largest before the first kill + 5 ticks: every ik target after
/// the gait's and the ik's kills; after the plant's, the targets the plant received, since those
/// published while it was down reach no servo), the plant resumes its world (the body's position
/// continuous across its restart, the sim time going on), nothing falls, and the summary names
/// every restart.
#[test]
fn the_chain_killed_mid_walk_restarts_without_a_jump() {
    let mut kills = [
        Kill::new("hexapod-gait", "gait", Goals::Ik, 3000),
        Kill::new("hexapod-ik", "ik", Goals::Ik, 6500),
        Kill::new("hexapod-sim-plant", "plant", Goals::Applied, 10000),
    ];
    let run = run_killing("launch/sim.toml", "chainkill", 12.0, &mut kills);
    assert_no_jump(&run, &kills);
    // the plant's restart: the first truth of a new publisher (its seq starts again)
    let truths = truths(&run.recording);
    let restart = truths
        .windows(2)
        .position(|w| w[1].header.seq < w[0].header.seq)
        .expect("truths of the restarted plant");
    let (last, first) = (&truths[restart], &truths[restart + 1]);
    // the clean walk: every sample of the steady walk outside the 3 s after each kill
    let walk_from = kills[0]
        .done_ns
        .expect("killed")
        .saturating_sub(1_500_000_000);
    let disturbed = |ns: u64| {
        kills
            .iter()
            .filter_map(|k| k.done_ns)
            .any(|at| (at..at + 3_000_000_000).contains(&ns))
    };
    let clean = truths
        .windows(2)
        .filter(|w| w[1].header.seq > w[0].header.seq)
        .filter(|w| w[1].header.stamp_ns >= walk_from && !disturbed(w[1].header.stamp_ns))
        .map(|w| distance(&w[0], &w[1]))
        .fold(0.0, f64::max);
    let across = distance(last, first);
    eprintln!(
        "body truth: {across:.5} m across the plant's restart (sim time {:.3} -> {:.3} s), \
         largest step per sample of the clean walk {clean:.5} m",
        last.sim_time_s, first.sim_time_s
    );
    // Twice the clean walk's largest step: a restarted plant that lost the pose puts the body
    // back at its start, centimetres away; the step across a good restart is one sample of the
    // walk plus the servos settling under the load again (3.4 mm against 3.0 on one CI run).
    assert!(
        across <= 2.0 * clean,
        "the body jumped {across} m across the plant's restart (the clean walk's largest step: {clean} m)"
    );
    assert!(
        first.sim_time_s >= last.sim_time_s - 0.011 && first.sim_time_s <= last.sim_time_s + 0.1,
        "the sim time went from {} to {} s across the plant's restart",
        last.sim_time_s,
        first.sim_time_s
    );
    let summary = run.summary_txt.expect("summary.txt");
    for name in ["gait", "ik", "plant"] {
        assert!(
            summary
                .lines()
                .any(|l| l.contains("restart") && l.contains(name)),
            "the summary does not name the restart of {name}:\n{summary}"
        );
    }
}

/// The servo-bus of the wire set SIGKILLed mid-walk: the gait holds what the servos hold while
/// the servo states are silent, the restarted bus goes on from the goals the servos hold (read
/// once at its start), and the goals it writes never step further than in the walk
/// before.
#[test]
fn a_servo_bus_killed_mid_walk_restarts_without_a_jump() {
    let mut kills = [Kill::new(
        "hexapod-servo-bus",
        "servo-bus",
        Goals::Written,
        3000,
    )];
    let run = run_killing("launch/sim-wire.toml", "buskill", 7.0, &mut kills);
    assert_no_jump(&run, &kills);
    let summary = run.summary_txt.expect("summary.txt");
    assert!(
        summary
            .lines()
            .any(|l| l.contains("restart") && l.contains("servo-bus")),
        "the summary does not name the restart of the servo-bus:\n{summary}"
    );
}

/// A leg out and a process of the chain SIGKILLed twice (issue 16): `set` walks forward at
/// 0.05 m/s, servo `servo_id` of leg `leg` (1-6, named `name`) gets `fault` 3 s after the
/// remote's start and heals at 13 s; `victims` (program, name in the set, the goals that count)
/// are killed at 3.8 s (while the five standing feet step home after the parking) and at 8 s
/// (walking on five). After each restart the robot goes on where it stands (no goal step of a
/// servo that has torque and answers beyond the walk's before the first kill, plus 5 ticks),
/// the leg is parked again (or still), five legs walk on and the leg rejoins after the heal;
/// nothing falls, and the summary tells both restarts and one rejoin.
fn killed_while_a_leg_is_out(
    set: &str,
    tag: &str,
    (servo_id, fault): (u8, &str),
    (leg, name): (u8, &str),
    victims: [(&'static str, &'static str, Goals); 2],
) {
    let path = std::env::temp_dir().join(format!("{tag}-{}.toml", std::process::id()));
    std::fs::write(
        &path,
        format!(
            "name = \"parked kill\"\n\
             description = \"walk forward while servo {servo_id} is {fault} from 3 to 13 s\"\n\
             [[segment]]\nlabel = \"stand\"\nduration_s = 1.0\nmode = \"combined\"\n\
             [[segment]]\nlabel = \"walk\"\nduration_s = 17.0\nvelocity_m_s = [0.05, 0.0]\n\
             [[event]]\nat_s = 3.0\nkind = \"servo-fault\"\nservo = {servo_id}\nfault = \"{fault}\"\n\
             [[event]]\nat_s = 13.0\nkind = \"servo-fault\"\nservo = {servo_id}\nfault = \"none\"\n"
        ),
    )
    .expect("write the scenario");
    let [(p0, n0, g0), (p1, n1, g1)] = victims;
    let mut kills = [Kill::new(p0, n0, g0, 3800), Kill::new(p1, n1, g1, 8000)];
    let run = run_killing_on(set, &path, tag, 30.0, &mut kills);
    assert_no_jump(&run, &kills);
    let feet = run.messages_on(hexapod_types::services::GAIT_FEET, |m| match m {
        hexapod_recorder::AnyMessage::FootTargets(f) => Some(*f),
        _ => None,
    });
    let parked_in = |from: u64, to: u64| {
        feet.iter()
            .filter(|f| (from..to).contains(&f.header.stamp_ns))
            .map(|f| f.parked_leg)
            .collect::<Vec<_>>()
    };
    const S: u64 = 1_000_000_000;
    let (first, second) = (
        kills[0].done_ns.expect("killed"),
        kills[1].done_ns.expect("killed"),
    );
    // before the first kill the leg was out; each restarted gait has it out again within 2.5 s
    // (the launcher's restart, the take-up and the parking from rest) until the next kill or
    // the heal, 5 s after the second kill
    let before = parked_in(first - S / 4, first);
    assert!(
        !before.is_empty() && before.iter().all(|l| *l == leg),
        "{name} was not parked before the first kill"
    );
    for (what, from, to) in [
        ("the first", first + 5 * S / 2, second),
        ("the second", second + 5 * S / 2, second + 5 * S),
    ] {
        let p = parked_in(from, to);
        assert!(
            !p.is_empty() && p.iter().all(|l| *l == leg),
            "after {what} restart {name} is not parked again: {:?}",
            p.iter().collect::<std::collections::BTreeSet<_>>()
        );
    }
    // walking on five after the second restart, from the truth: 40 % of 0.05 m/s or more
    let truth = truths(&run.recording);
    let x_at = |ns: u64| {
        truth
            .iter()
            .min_by_key(|t| t.header.stamp_ns.abs_diff(ns))
            .map(|t| t.position_m[0])
            .expect("truth")
    };
    let (from, to) = (second + 5 * S / 2, second + 5 * S);
    let speed = (x_at(to) - x_at(from)) / 2.5;
    eprintln!("{tag}: on five legs after the second restart: {speed:.4} m/s forward");
    assert!(
        speed >= 0.02,
        "{speed:.4} m/s on five legs after the restart"
    );
    // the heal (5 s after the second kill) brings the leg back within 2.5 s
    let back = parked_in(second + 8 * S, second + 9 * S);
    assert!(
        !back.is_empty() && back.iter().all(|l| *l == 0),
        "{name} did not rejoin after the heal"
    );
    // the summary tells the two restarts and the one parking, rejoin and heal, and no
    // rejoin at a restart (a restarted gait's first targets have the leg parked)
    let summary = run.summary_txt.expect("summary.txt");
    let count = |what: &str| summary.lines().filter(|l| l.contains(what)).count();
    for victim in [n0, n1] {
        let times = [n0, n1].iter().filter(|n| **n == victim).count();
        assert_eq!(
            count(&format!("{victim}: killed by SIGKILL; restarted")),
            times,
            "{summary}"
        );
    }
    assert_eq!(count(&format!("{name} rejoined the gait")), 1, "{summary}");
}

/// [`killed_while_a_leg_is_out`], the gait killed twice, with LM femur (ID 15) overloaded: limp, torque off, on
/// the services face. Before the take-up went servo by servo, the limp servo made the
/// restarted gait take up every servo's present position (the loaded femurs' sag: a 25-tick
/// goal step).
#[test]
fn a_gait_killed_while_a_leg_is_parked_parks_it_again_and_walks_on() {
    killed_while_a_leg_is_out(
        "launch/sim.toml",
        "parkedkill",
        (15, "overload"),
        (2, "LM"),
        [GAIT, GAIT],
    );
}

/// The same with RF coxa (ID 2) silent on the wire, through the real servo-bus
/// (`launch/sim-wire.toml`): the bus keeps the silent servo's last reading, and a restarted
/// gait takes it up there (it holds its last goal). Before, states with a servo offline did not
/// start the gait, which then started from its default stance after 500 ms.
#[test]
fn a_gait_killed_while_a_servo_is_silent_on_the_wire_parks_its_leg_again() {
    killed_while_a_leg_is_out(
        "launch/sim-wire.toml",
        "silentkill",
        (2, "silent"),
        (4, "RF"),
        [GAIT, GAIT],
    );
}

const GAIT: (&str, &str, Goals) = ("hexapod-gait", "gait", Goals::Ik);

/// [`killed_while_a_leg_is_out`] with the rest of the chain: the ik killed while the five step
/// home and the plant while five legs walk, LM femur overloaded on the services face. The
/// plant's snapshot carries the fault across its restart (a plant that forgot it would heal
/// the servo and the leg would rejoin at once).
#[test]
fn the_ik_and_the_plant_killed_while_a_leg_is_parked_keep_it_parked() {
    killed_while_a_leg_is_out(
        "launch/sim.toml",
        "parkedchain",
        (15, "overload"),
        (2, "LM"),
        [
            ("hexapod-ik", "ik", Goals::Ik),
            ("hexapod-sim-plant", "plant", Goals::Applied),
        ],
    );
}

/// The same with the real servo-bus SIGKILLed while RF coxa (ID 2) is silent on the wire
/// (`launch/sim-wire.toml`), then the gait: the restarted bus goes on without the dead servo
/// (before, it refused to start and the launcher stopped the set), and the gait restarted after
/// it takes up a pose with a servo never read (before, it waited 500 ms and started from its
/// default stance).
#[test]
fn a_servo_bus_killed_while_a_servo_is_silent_restarts_without_it() {
    killed_while_a_leg_is_out(
        "launch/sim-wire.toml",
        "silentbus",
        (2, "silent"),
        (4, "RF"),
        [("hexapod-servo-bus", "servo-bus", Goals::Written), GAIT],
    );
}
