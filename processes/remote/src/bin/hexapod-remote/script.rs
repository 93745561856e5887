//! `script FILE`: plays a scenario through the processes, in real time or in simulated time.
//!
//! The shell around [`ScriptCore`], which holds the playback's rules (the clock from the first
//! tick, the repeat, the grace period, the stop when interrupted): a 10 ms WaitSet interval
//! becomes its ticks, CLOCK_MONOTONIC their times, and what it returns is published here. With
//! `--clock sim` the ticks are the simulated clock's INPUT phases instead, at their times, each
//! answered once its events and command are out (hexapod_types::clock).

use std::time::Duration;

use anyhow::Context;
use hexapod_remote::scenario::Scenario;
use hexapod_remote::script_core::{ScriptAction, ScriptCore, ScriptEvent, TICK_NS};
use hexapod_types::clock::{ClockFollower, ClockMode};
use hexapod_types::ipc::{Ipc, Shutdown};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{MotionCommand, SimControl, clock_phase, services};
use iceoryx2::prelude::CallbackProgression;

pub fn run(
    ipc: &Ipc,
    scenario: Scenario,
    grace_s: f64,
    quiet: bool,
    clock: ClockMode,
) -> anyhow::Result<()> {
    let mut commands = ipc
        .publisher::<MotionCommand>(services::MOTION_COMMAND)
        .with_context(|| format!("opening the publisher of {}", services::MOTION_COMMAND))?;
    let mut sim = ipc
        .publisher::<SimControl>(services::SIM_CONTROL)
        .with_context(|| format!("opening the publisher of {}", services::SIM_CONTROL))?;
    eprintln!(
        "[script] playing `{}` ({:.1} s, {} segments, {} events) in domain `{}`",
        scenario.name,
        scenario.duration_s(),
        scenario.segments.len(),
        scenario.events.len(),
        ipc.domain()
    );
    let mut core = ScriptCore::new(scenario, grace_s, quiet);
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let (mut n_commands, mut n_events) = (0u64, 0u64);
    let mut played_s = None;
    let mut carry_out = |actions: Vec<ScriptAction>| {
        let mut end = false;
        for action in actions {
            match action {
                ScriptAction::PublishCommand { command, origin_ns } => {
                    match commands.publish(command, origin_ns) {
                        Ok(_) => n_commands += 1,
                        Err(e) => ipc.fault(&format!("cannot publish command: {e}")),
                    }
                }
                ScriptAction::PublishSim { event, origin_ns } => {
                    match sim.publish(event, origin_ns) {
                        Ok(_) => n_events += 1,
                        Err(e) => ipc.fault(&format!("cannot publish sim event: {e}")),
                    }
                }
                ScriptAction::Notice(text) => eprintln!("[script] {text}"),
                ScriptAction::Finished { played_s: s } => {
                    played_s = Some(s);
                    end = true;
                }
                ScriptAction::Interrupted => {
                    eprintln!("[script] interrupted; sent a stop");
                    end = true;
                }
            }
        }
        end
    };
    let shutdown = match clock {
        ClockMode::Real => {
            let tick = waitset
                .attach_interval(Duration::from_nanos(TICK_NS))
                .map_err(|e| anyhow::anyhow!("cannot attach the player's tick: {e:?}"))?;
            ipc.run(&waitset, |id| {
                if id.has_event_from(&tick)
                    && carry_out(core.on_event(ScriptEvent::Tick {
                        now_ns: monotonic_ns(),
                    }))
                {
                    return CallbackProgression::Stop;
                }
                CallbackProgression::Continue
            })?
        }
        ClockMode::Sim => {
            let follower = ClockFollower::new(ipc, clock_phase::bit(clock_phase::INPUT))
                .context("cannot follow the simulated clock")?;
            let on_clock = hexapod_types::ipc::Woken::attach(&waitset, follower.listener())
                .context("cannot attach the clock")?;
            ipc.run(&waitset, |id| {
                if !on_clock.is(id) {
                    return CallbackProgression::Continue;
                }
                if let Some(c) = follower.next(ipc) {
                    let end = carry_out(core.on_event(ScriptEvent::Tick { now_ns: c.now_ns }));
                    follower.answer(ipc, &c, 0);
                    if end {
                        return CallbackProgression::Stop;
                    }
                }
                CallbackProgression::Continue
            })?
        }
    };
    if shutdown != Shutdown::Stopped {
        carry_out(core.on_event(ScriptEvent::Shutdown {
            now_ns: hexapod_types::time::now_ns(),
        }));
        return Ok(());
    }
    if let Some(played_s) = played_s {
        eprintln!(
            "[script] done: `{}` played in {played_s:.1} s, {n_commands} commands, {n_events} sim events",
            core.scenario().name
        );
    }
    Ok(())
}
