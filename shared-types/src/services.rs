//! Service names: the one place they are spelled. The same names are the MCAP topics.

/// Raw Commander frames ([`crate::RemoteFrame`]), about 30 Hz.
pub const REMOTE_FRAME: &str = "hexapod/remote/frame";
/// Motion commands ([`crate::MotionCommand`]), on change and at least 10 Hz.
pub const MOTION_COMMAND: &str = "hexapod/motion/command";
/// IMU samples ([`crate::ImuSample`]), 100 Hz.
pub const IMU_SAMPLE: &str = "hexapod/imu/sample";
/// Foot targets ([`crate::FootTargets`]), at the control rate.
pub const GAIT_FEET: &str = "hexapod/gait/feet";
/// The gait's estimate of the body's motion ([`crate::Odometry`]), one per FootTargets.
pub const GAIT_ODOMETRY: &str = "hexapod/gait/odometry";
/// Joint targets ([`crate::JointTargets`]), one per FootTargets.
pub const IK_JOINTS: &str = "hexapod/ik/joints";
/// Servo states ([`crate::ServoStates`]), as the bus allows.
pub const SERVO_STATE: &str = "hexapod/servo/state";
/// Simulator ground truth ([`crate::BodyTruth`]).
pub const SIM_TRUTH: &str = "hexapod/sim/truth";
/// Simulator control ([`crate::SimControl`]), on change.
pub const SIM_CONTROL: &str = "hexapod/sim/control";
/// Raw readings of the simulated IMU ([`crate::ImuRaw`]), 100 Hz; `hexapod-imu sim` fuses them.
pub const SIM_IMU_RAW: &str = "hexapod/sim/imu_raw";
/// The simulated clock of a set in sim time ([`crate::SimClock`]), one per phase of each tick,
/// from the sim-plant ([`crate::clock`]).
pub const SIM_CLOCK: &str = "hexapod/sim/clock";
/// Prefix of the followers' answers to the simulated clock ([`crate::ClockAck`]), one service
/// per process: `hexapod/sim/ack/gait`.
pub const SIM_ACK_PREFIX: &str = "hexapod/sim/ack/";
/// The launcher's own events ([`crate::LaunchEvent`]: a process started, became ready, exited
/// or was killed, a restart scheduled, given up, stopped), as they happen. `hexapod-launch`
/// creates it with a history, so a subscriber that comes late (the recorder, a restarted
/// recorder) still gets the events before it.
pub const LAUNCH_EVENTS: &str = "hexapod/launch/events";
/// Prefix of the per-process diagnostics services ([`crate::Diagnostics`]), 1 Hz.
pub const DIAG_PREFIX: &str = "hexapod/diag/";

/// Every fixed service with its payload's type name (`("hexapod/gait/feet", "FootTargets")`), for
/// tools that open them all (the recorder). Made from the table of the messages
/// ([`crate::catalog`]): the per-process services (a prefix ending in `/`) are not in it.
pub const ALL: [(&str, &str); crate::catalog::FIXED_SERVICES] = crate::catalog::fixed_services();

/// The iceoryx2 node names of the project's own processes, each with a diagnostics service
/// ([`diag`]): a recorder subscribes to those at start instead of waiting for discovery to find
/// them.
pub const PROCESSES: [&str; 12] = [
    "gait",
    "ik",
    "imu",
    "remote",
    "servo-bus",
    "sim-plant",
    "recorder",
    "live",
    "link",
    "top",
    "launch",
    "replay",
];

/// The diagnostics service of `process`.
pub fn diag(process: &str) -> String {
    format!("{DIAG_PREFIX}{process}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_are_unique_and_under_hexapod() {
        let mut names: Vec<&str> = super::ALL.iter().map(|(n, _)| *n).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), super::ALL.len());
        assert!(names.iter().all(|n| n.starts_with("hexapod/")));
        assert_eq!(super::diag("gait"), "hexapod/diag/gait");
    }
}
