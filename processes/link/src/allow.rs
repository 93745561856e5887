//! The allow-lists: which services cross the link, and which way. Each host's link has two lists
//! of service-name patterns (`*` any run of characters, `?` one, upstream's
//! [`iceoryx2_link_backend::AllowList`]): `outbound` (from this host to the peer) and `inbound`
//! (from the peer to this host). A service in neither list does not cross; a service that matches
//! both is refused (a direction must be meant, never guessed).
//!
//! The defaults per role are the issue's: the robot sends what watching needs (servo states, IMU
//! samples, feet and odometry, joints, the sim's truth when a sim runs, diagnostics, launch
//! events) and takes only motion commands (and the sim's control with `--sim`); the laptop is
//! the mirror image. The link's own latency probe is added to both (laptop to robot the probe,
//! back the echo).

use std::path::Path;

use hexapod_types::services;
use iceoryx2_link_backend::AllowList;
use serde::Deserialize;

/// The link's latency probe, laptop to robot ([`crate::probe`]).
pub const LINK_PROBE: &str = "hexapod/link/probe";
/// The probe's echo, robot to laptop.
pub const LINK_ECHO: &str = "hexapod/link/echo";

/// Which host this link runs on: picks the default lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    /// The robot (the BeagleBone, or the sim standing in for it): answers the probe.
    Robot,
    /// The laptop next to it: sends commands and the probe.
    Laptop,
}

/// The way a service crosses, seen from this host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From this host to the peer.
    Outbound,
    /// From the peer to this host.
    Inbound,
}

/// Why a list cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum AllowError {
    /// The lists file cannot be read.
    #[error("cannot read the allow-lists file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The lists file is not the expected TOML.
    #[error(
        "the allow-lists file {path} is not valid: {message} (expected `outbound = [..]` and `inbound = [..]`, lists of service-name patterns)"
    )]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A pattern that cannot name a hexapod service.
    #[error(
        "the pattern `{0}` is empty or not under `hexapod/`: only the stack's services may cross"
    )]
    BadPattern(String),
}

/// What robot sends to the laptop by default.
fn robot_outbound() -> Vec<String> {
    [
        services::SERVO_STATE,
        services::IMU_SAMPLE,
        services::GAIT_FEET,
        services::GAIT_ODOMETRY,
        services::IK_JOINTS,
        services::SIM_TRUTH,
        services::LAUNCH_EVENTS,
        LINK_ECHO,
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(std::iter::once(format!("{}*", services::DIAG_PREFIX)))
    .collect()
}

/// What the laptop sends to the robot by default: commands only (and the sim's control).
fn laptop_outbound(sim: bool) -> Vec<String> {
    let mut v = vec![services::MOTION_COMMAND.to_string(), LINK_PROBE.to_string()];
    if sim {
        v.push(services::SIM_CONTROL.to_string());
    }
    v
}

/// The two lists of one host's link.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllowLists {
    /// Patterns of the services sent from this host to the peer.
    #[serde(default)]
    pub outbound: Vec<String>,
    /// Patterns of the services taken from the peer into this host.
    #[serde(default)]
    pub inbound: Vec<String>,
}

impl AllowLists {
    /// The defaults of `role`; `sim` adds `hexapod/sim/control` (laptop to robot).
    pub fn for_role(role: Role, sim: bool) -> Self {
        match role {
            Role::Robot => Self {
                outbound: robot_outbound(),
                inbound: laptop_outbound(sim),
            },
            Role::Laptop => Self {
                outbound: laptop_outbound(sim),
                inbound: robot_outbound(),
            },
        }
    }

    /// Lists from a TOML file (`outbound = [..]`, `inbound = [..]`); they replace the defaults.
    pub fn load(path: &Path) -> Result<Self, AllowError> {
        let text = std::fs::read_to_string(path).map_err(|source| AllowError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            AllowError::Parse { message, .. } => AllowError::Parse {
                path: path.display().to_string(),
                message,
            },
            other => other,
        })
    }

    /// Lists from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, AllowError> {
        let lists: Self = toml::from_str(text).map_err(|e| AllowError::Parse {
            path: String::new(),
            message: e.message().to_string(),
        })?;
        lists.validate()?;
        Ok(lists)
    }

    /// Adds patterns (from the command line) to the lists.
    pub fn extend(&mut self, outbound: &[String], inbound: &[String]) -> Result<(), AllowError> {
        self.outbound.extend_from_slice(outbound);
        self.inbound.extend_from_slice(inbound);
        self.validate()
    }

    /// Every pattern names a hexapod service: the link never carries a foreign system's
    /// services, nor its own wake service.
    fn validate(&self) -> Result<(), AllowError> {
        for p in self.outbound.iter().chain(&self.inbound) {
            if !p.starts_with("hexapod/") {
                return Err(AllowError::BadPattern(p.clone()));
            }
        }
        Ok(())
    }

    /// The matcher of these lists.
    pub fn matcher(&self) -> Matcher {
        Matcher {
            outbound: AllowList::new(&self.outbound),
            inbound: AllowList::new(&self.inbound),
        }
    }
}

/// The lists compiled for lookups by name.
#[derive(Debug, Clone)]
pub struct Matcher {
    outbound: AllowList,
    inbound: AllowList,
}

impl Matcher {
    /// The way `service` crosses, or `None` when it does not (in neither list, or in both).
    pub fn direction(&self, service: &str) -> Option<Direction> {
        match (self.outbound.admits(service), self.inbound.admits(service)) {
            (true, false) => Some(Direction::Outbound),
            (false, true) => Some(Direction::Inbound),
            _ => None,
        }
    }

    /// Whether `service` is in both lists (refused, and worth saying so).
    pub fn is_ambiguous(&self, service: &str) -> bool {
        self.outbound.admits(service) && self.inbound.admits(service)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_takes_only_commands_and_sends_what_watching_needs() {
        let m = AllowLists::for_role(Role::Robot, false).matcher();
        assert_eq!(
            m.direction(services::MOTION_COMMAND),
            Some(Direction::Inbound)
        );
        assert_eq!(
            m.direction(services::SERVO_STATE),
            Some(Direction::Outbound)
        );
        assert_eq!(m.direction("hexapod/diag/gait"), Some(Direction::Outbound));
        assert_eq!(
            m.direction(services::LAUNCH_EVENTS),
            Some(Direction::Outbound)
        );
        // without a sim the robot refuses the sim's control; the raw frames stay home
        assert_eq!(m.direction(services::SIM_CONTROL), None);
        assert_eq!(m.direction(services::REMOTE_FRAME), None);
        assert_eq!(m.direction(services::SIM_IMU_RAW), None);
        let sim = AllowLists::for_role(Role::Robot, true).matcher();
        assert_eq!(
            sim.direction(services::SIM_CONTROL),
            Some(Direction::Inbound)
        );
    }

    #[test]
    fn the_laptop_is_the_robots_mirror_image() {
        for sim in [false, true] {
            let robot = AllowLists::for_role(Role::Robot, sim);
            let laptop = AllowLists::for_role(Role::Laptop, sim);
            assert_eq!(robot.outbound, laptop.inbound);
            assert_eq!(robot.inbound, laptop.outbound);
        }
        let m = AllowLists::for_role(Role::Laptop, false).matcher();
        assert_eq!(
            m.direction(services::MOTION_COMMAND),
            Some(Direction::Outbound)
        );
        assert_eq!(m.direction(services::IK_JOINTS), Some(Direction::Inbound));
    }

    #[test]
    fn a_service_in_both_lists_does_not_cross() {
        let mut lists = AllowLists::for_role(Role::Robot, false);
        lists.extend(&[], &["hexapod/servo/*".into()]).unwrap();
        let m = lists.matcher();
        assert_eq!(m.direction(services::SERVO_STATE), None);
        assert!(m.is_ambiguous(services::SERVO_STATE));
    }

    #[test]
    fn a_file_replaces_the_defaults_and_bad_patterns_are_refused() {
        let lists = AllowLists::from_toml_str(
            "outbound = [\"hexapod/gait/*\"]\ninbound = [\"hexapod/motion/command\"]",
        )
        .unwrap();
        let m = lists.matcher();
        assert_eq!(m.direction(services::GAIT_FEET), Some(Direction::Outbound));
        assert_eq!(m.direction(services::SERVO_STATE), None);
        assert!(matches!(
            AllowLists::from_toml_str("outbound = [\"*\"]"),
            Err(AllowError::BadPattern(_))
        ));
        assert!(matches!(
            AllowLists::from_toml_str("outbond = []"),
            Err(AllowError::Parse { .. })
        ));
        let mut lists = AllowLists::for_role(Role::Laptop, false);
        assert!(lists.extend(&["iox2/anything".into()], &[]).is_err());
    }
}
