//! `script FILE`: plays a scenario in real time through the processes.
//!
//! A 10 ms WaitSet interval drives the library's [`Player`]: commands go out the moment a segment
//! changes and at 20 Hz meanwhile, simulator events on `hexapod/sim/control` at their time. The
//! scenario's clock is CLOCK_MONOTONIC since the first tick. At the end the final stop is sent for
//! a short grace period (readers get the last samples before this publisher goes away), a summary
//! is printed and the process exits 0.

use std::time::Duration;

use hexapod_remote::mapping::mode_name;
use hexapod_remote::scenario::{Player, Scenario};
use hexapod_types::ipc::{Ipc, Shutdown};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{MotionCommand, SimControl, motion_flags, services};
use iceoryx2::prelude::CallbackProgression;

/// Resolution of the player's clock.
const TICK: Duration = Duration::from_millis(10);
/// Unchanged commands are repeated after this long: with the 10 ms tick, gaps of 50-60 ms (~20 Hz).
const REPEAT_S: f64 = 0.045;

pub fn run(ipc: &Ipc, scenario: Scenario, grace_s: f64, quiet: bool) -> anyhow::Result<()> {
    let mut commands = ipc.publisher::<MotionCommand>(services::MOTION_COMMAND)?;
    let mut sim = ipc.publisher::<SimControl>(services::SIM_CONTROL)?;
    let duration = scenario.duration_s();
    let grace = if grace_s.is_finite() {
        grace_s.clamp(0.0, 60.0)
    } else {
        1.0
    };
    eprintln!(
        "[script] playing `{}` ({:.1} s, {} segments, {} events) in domain `{}`",
        scenario.name,
        duration,
        scenario.segments.len(),
        scenario.events.len(),
        ipc.domain()
    );
    let mut player = Player::new(scenario, REPEAT_S);
    let waitset = ipc.waitset()?;
    let tick = waitset
        .attach_interval(TICK)
        .map_err(|e| anyhow::anyhow!("cannot attach the player's tick: {e:?}"))?;
    let mut start_ns = 0u64;
    let (mut n_commands, mut n_events) = (0u64, 0u64);
    let mut last_progress_s = 0.0;
    let shutdown = ipc.run(&waitset, |id| {
        if !id.has_event_from(&tick) {
            return CallbackProgression::Continue;
        }
        let now = monotonic_ns();
        if start_ns == 0 {
            start_ns = now;
        }
        let t = now.saturating_sub(start_ns) as f64 / 1e9;
        let step = player.tick(t);
        for e in step.events {
            match sim.publish(e, now) {
                Ok(_) => n_events += 1,
                Err(err) => ipc.fault(&format!("cannot publish sim event: {err}")),
            }
            if !quiet {
                eprintln!(
                    "[script] {t:6.2} s  sim event {} floor rpy [{:.1}, {:.1}, {:.1}] deg",
                    match e.command {
                        hexapod_types::sim_command::FLOOR_STEP => "floor-step",
                        hexapod_types::sim_command::FLOOR_RAMP => "floor-ramp",
                        _ => "reset",
                    },
                    e.floor_rpy_rad[0].to_degrees(),
                    e.floor_rpy_rad[1].to_degrees(),
                    e.floor_rpy_rad[2].to_degrees()
                );
            }
        }
        if let Some(c) = step.command {
            match commands.publish(c, now) {
                Ok(_) => n_commands += 1,
                Err(err) => ipc.fault(&format!("cannot publish command: {err}")),
            }
        }
        if let Some(i) = step.entered_segment
            && !quiet
        {
                let s = &player.scenario().segments[i];
                eprintln!(
                    "[script] {t:6.2}/{duration:.1} s  segment {}/{}: {}  v [{:+.3}, {:+.3}] m/s, yaw {:+.2} rad/s, height {:+.3} m/s, mode {}",
                    i + 1,
                    player.scenario().segments.len(),
                    if s.label.is_empty() { "(no label)" } else { &s.label },
                    s.velocity_m_s[0],
                    s.velocity_m_s[1],
                    s.yaw_rate_rad_s,
                    s.height_rate_m_s,
                    mode_name(s.mode.wire())
                );
        }
        if !quiet && t - last_progress_s >= 10.0 && !step.finished {
            last_progress_s = t;
            eprintln!("[script] {t:6.1}/{duration:.1} s  ({:.0} %)", 100.0 * t / duration);
        }
        if step.finished && t >= duration + grace {
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })?;
    if shutdown != Shutdown::Stopped {
        // Interrupted: leave the robot with a stop, not the last segment's command.
        let stop = MotionCommand {
            flags: motion_flags::STOP,
            ..MotionCommand::default()
        };
        let _ = commands.publish(stop, monotonic_ns());
        eprintln!("[script] interrupted; sent a stop");
        return Ok(());
    }
    let played = monotonic_ns().saturating_sub(start_ns) as f64 / 1e9;
    eprintln!(
        "[script] done: `{}` played in {played:.1} s, {n_commands} commands, {n_events} sim events",
        player.scenario().name
    );
    Ok(())
}
