//! The live view's event core: which channels a client sees, and what goes out on them for each
//! message of the stack. No sockets and no clock here: the binary hands it the services found
//! and the messages drained (with their arrival time), and an [`Outlet`] that says which topics a
//! client is watching and carries the encoded messages to the server.
//!
//! - Every hexapod service is a channel named as the service, JSON with its JSON schema
//!   ([`ChannelSpec::service`]), each advertised once however often discovery reports it.
//! - The 3D view (`foxglove/tf`, `foxglove/scene`) is advertised from the start and built from
//!   the same messages by the same [`Scene`] as the recording's, so the two look the same.
//! - Nothing is encoded for a topic nobody watches: with no client the core only keeps the 3D
//!   view's state (the latest truth, IMU, body height) up to date.
//! - A message's log time is its stamp (CLOCK_MONOTONIC, as in the recording), or its arrival
//!   time when it was never stamped.
//! - [`DrainClock`]: the subscribers are drained on every tick while a client is connected, and
//!   only every [`IDLE_DRAIN_NS`] while none is (the view's state needs only the latest values).

use std::collections::BTreeSet;

use hexapod_types::RobotDescription;
use hexapod_viz::{AnyMessage, ChannelSpec, Kind, Scene, ViewChannel};

/// Where the core's messages go: the Foxglove server's channels, or a test's list.
pub trait Outlet {
    /// Whether a client reads `topic` now (is subscribed to its channel).
    fn wants(&self, topic: &str) -> bool;
    /// Sends one encoded message on `topic`'s channel with its log time.
    fn send(&mut self, topic: &str, log_time_ns: u64, data: &[u8]);
}

/// How the live view is built.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// The robot drawn in the 3D view; `None` serves the services only.
    pub robot: Option<RobotDescription>,
    /// Most 3D view updates per second of message time (the recorder's default: 30).
    pub scene_rate_hz: f64,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            robot: Some(RobotDescription::phantomx()),
            scene_rate_hz: 30.0,
        }
    }
}

/// Counters since the start, for the exit line and the tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Messages of the services handed to the core.
    pub received: u64,
    /// Messages sent to the server (services and 3D view).
    pub sent: u64,
    /// Bytes of the messages sent.
    pub bytes_sent: u64,
    /// Service messages not encoded because no client watched their topic.
    pub unwatched: u64,
}

/// How often the subscribers are drained while no client is connected: the view's state needs
/// only the latest truth, IMU sample and body height, and a subscriber's buffer (64 messages)
/// holds 0.64 s of a 100 Hz service, so nothing is lost meanwhile.
pub const IDLE_DRAIN_NS: u64 = 500_000_000;

/// Decides, on each drain tick, whether to drain: always while a client is connected (it sees
/// the stream at the tick rate), at most every `idle_ns` while none is.
#[derive(Debug, Clone)]
pub struct DrainClock {
    idle_ns: u64,
    last_ns: Option<u64>,
}

impl DrainClock {
    /// A clock that drains at least every `idle_ns` with no client.
    pub fn new(idle_ns: u64) -> Self {
        Self {
            idle_ns,
            last_ns: None,
        }
    }

    /// Whether the tick at `now_ns` drains, with `clients` connected; a drain is remembered.
    pub fn due(&mut self, now_ns: u64, clients: usize) -> bool {
        let due = clients > 0
            || match self.last_ns {
                None => true,
                // A clock going back (it never should) drains rather than waits.
                Some(last) => now_ns < last || now_ns - last >= self.idle_ns,
            };
        if due {
            self.last_ns = Some(now_ns);
        }
        due
    }
}

impl Default for DrainClock {
    fn default() -> Self {
        Self::new(IDLE_DRAIN_NS)
    }
}

/// The live view's state.
#[derive(Debug)]
pub struct LiveCore {
    scene: Option<Scene>,
    known: BTreeSet<String>,
    json: Vec<u8>,
    view: Vec<u8>,
    stats: LiveStats,
}

impl LiveCore {
    /// A core with no service known yet.
    pub fn new(config: &LiveConfig) -> Self {
        Self {
            scene: config
                .robot
                .as_ref()
                .map(|d| Scene::new(d, config.scene_rate_hz)),
            known: BTreeSet::new(),
            json: Vec::with_capacity(4096),
            view: Vec::with_capacity(8192),
            stats: LiveStats::default(),
        }
    }

    /// The services every set may have, known by name before anything publishes on them (the
    /// table of the messages' fixed services), each with its kind.
    pub fn fixed_services() -> Vec<(String, Kind)> {
        hexapod_types::services::ALL
            .iter()
            .filter_map(|(name, _)| Kind::for_service(name).map(|k| (name.to_string(), k)))
            .collect()
    }

    /// The 3D view's channels (none without a robot), to advertise at start.
    pub fn view_channels(&self) -> Vec<ChannelSpec> {
        match self.scene {
            Some(_) => ViewChannel::ALL.map(ChannelSpec::view).to_vec(),
            None => Vec::new(),
        }
    }

    /// Services found (at start, or by a discovery scan): the channels of those not known yet,
    /// in the order given. The caller opens a subscriber and advertises a channel for each.
    pub fn services(&mut self, found: &[(String, Kind)]) -> Vec<ChannelSpec> {
        found
            .iter()
            .filter(|(name, _)| self.known.insert(name.clone()))
            .map(|(name, kind)| ChannelSpec::service(name, *kind))
            .collect()
    }

    /// Whether `service` has been handed out as a channel.
    pub fn is_known(&self, service: &str) -> bool {
        self.known.contains(service)
    }

    /// One message of `service`, received at `receive_ns`: sent as JSON if a client watches the
    /// service, and through the 3D view.
    pub fn message(
        &mut self,
        service: &str,
        msg: &AnyMessage,
        receive_ns: u64,
        out: &mut impl Outlet,
    ) {
        self.stats.received += 1;
        let stamp = msg.header().stamp_ns;
        let log_time = if stamp != 0 { stamp } else { receive_ns };
        if out.wants(service) {
            self.json.clear();
            msg.write_json(&mut self.json);
            out.send(service, log_time, &self.json);
            self.stats.sent += 1;
            self.stats.bytes_sent += self.json.len() as u64;
        } else {
            self.stats.unwatched += 1;
        }
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        let (buf, stats) = (&mut self.view, &mut self.stats);
        scene.update(msg, |v| {
            let topic = v.channel().topic();
            if out.wants(topic) {
                buf.clear();
                v.encode(buf);
                out.send(topic, v.stamp_ns(), buf);
                stats.sent += 1;
                stats.bytes_sent += buf.len() as u64;
            }
        });
    }

    /// The counters so far.
    pub fn stats(&self) -> LiveStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::messages::JOINTS;
    use hexapod_types::{BodyTruth, Diagnostics, FootTargets, ServoStates, services};
    use hexapod_viz::foxglove::Encode as _;
    use hexapod_viz::foxglove::messages::{FrameTransforms, SceneUpdate};

    /// A client watching some topics; records what it was sent.
    #[derive(Default)]
    struct Client {
        watching: Vec<String>,
        got: Vec<(String, u64, Vec<u8>)>,
    }

    impl Client {
        fn watching(topics: &[&str]) -> Self {
            Self {
                watching: topics.iter().map(|t| t.to_string()).collect(),
                got: Vec::new(),
            }
        }
        fn on(&self, topic: &str) -> Vec<&(String, u64, Vec<u8>)> {
            self.got.iter().filter(|(t, ..)| t == topic).collect()
        }
    }

    impl Outlet for Client {
        fn wants(&self, topic: &str) -> bool {
            self.watching.iter().any(|t| t == topic)
        }
        fn send(&mut self, topic: &str, log_time_ns: u64, data: &[u8]) {
            self.got
                .push((topic.to_string(), log_time_ns, data.to_vec()));
        }
    }

    fn servo(stamp_ns: u64) -> AnyMessage {
        let mut s = ServoStates {
            present_ticks: [512; JOINTS],
            ..ServoStates::default()
        };
        s.header.stamp_ns = stamp_ns;
        s.into()
    }

    #[test]
    fn every_service_is_one_channel_with_the_recordings_schema() {
        let mut core = LiveCore::new(&LiveConfig::default());
        let fixed = LiveCore::fixed_services();
        assert_eq!(fixed.len(), services::ALL.len());
        let first = core.services(&fixed);
        assert_eq!(first.len(), fixed.len());
        for (spec, (name, kind)) in first.iter().zip(&fixed) {
            assert_eq!(spec, &ChannelSpec::service(name, *kind));
            assert_eq!(spec.message_encoding, "json");
        }
        // A scan finds them again, and a diagnostics service that appeared: only that is new.
        let mut scan = fixed.clone();
        scan.push((services::diag("gait"), Kind::Diagnostics));
        let second = core.services(&scan);
        assert_eq!(
            second.iter().map(|c| c.topic.as_str()).collect::<Vec<_>>(),
            ["hexapod/diag/gait"]
        );
        assert!(core.services(&scan).is_empty());
        assert!(core.is_known("hexapod/diag/gait") && !core.is_known("hexapod/diag/ik"));
    }

    #[test]
    fn the_3d_view_is_advertised_only_with_a_robot() {
        let with = LiveCore::new(&LiveConfig::default()).view_channels();
        assert_eq!(
            with.iter().map(|c| c.topic.as_str()).collect::<Vec<_>>(),
            ["foxglove/tf", "foxglove/scene"]
        );
        assert!(with.iter().all(|c| c.message_encoding == "protobuf"));
        let without = LiveCore::new(&LiveConfig {
            robot: None,
            ..LiveConfig::default()
        });
        assert!(without.view_channels().is_empty());
    }

    #[test]
    fn a_watched_service_gets_its_json_with_the_stamp_as_log_time() {
        let mut core = LiveCore::new(&LiveConfig::default());
        let mut client = Client::watching(&[services::GAIT_FEET]);
        let mut f = FootTargets {
            body_height_m: 0.08,
            ..FootTargets::default()
        };
        f.feet_m[2] = [0.1, 0.2, -0.09];
        f.header.stamp_ns = 7_000;
        let msg = AnyMessage::from(f);
        core.message(services::GAIT_FEET, &msg, 9_000, &mut client);
        let got = client.on(services::GAIT_FEET);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].1, 7_000);
        assert_eq!(Kind::FootTargets.decode_json(&got[0].2).expect("JSON"), msg);
        // Never stamped: the arrival time stands in.
        let mut d = Diagnostics::default();
        d.header.stamp_ns = 0;
        let mut client = Client::watching(&["hexapod/diag/x"]);
        core.message("hexapod/diag/x", &d.into(), 9_000, &mut client);
        assert_eq!(client.got[0].1, 9_000);
        let s = core.stats();
        assert_eq!((s.received, s.sent, s.unwatched), (2, 2, 0));
    }

    #[test]
    fn nothing_is_encoded_for_a_topic_nobody_watches() {
        let mut core = LiveCore::new(&LiveConfig::default());
        let mut nobody = Client::default();
        for i in 1..=10 {
            core.message(
                services::SERVO_STATE,
                &servo(i * 40_000_000),
                0,
                &mut nobody,
            );
        }
        assert!(nobody.got.is_empty());
        let s = core.stats();
        assert_eq!(
            (s.received, s.sent, s.unwatched, s.bytes_sent),
            (10, 0, 10, 0)
        );
    }

    #[test]
    fn the_view_goes_to_its_watchers_and_keeps_its_state_without_them() {
        let mut core = LiveCore::new(&LiveConfig::default());
        // The truth arrives while nobody watches: nothing is sent, but the view remembers it.
        let mut t = BodyTruth::default();
        t.header.stamp_ns = 1_000_000_000;
        t.position_m = [0.5, 0.0, 0.1];
        t.contact = [1; 6];
        core.message(services::SIM_TRUTH, &t.into(), 0, &mut Client::default());
        let mut client = Client::watching(&["foxglove/tf", "foxglove/scene"]);
        core.message(services::SERVO_STATE, &servo(1_010_000_000), 0, &mut client);
        // Only the view's topics: the servo state's own channel is not watched.
        assert!(client.on(services::SERVO_STATE).is_empty());
        let tf = client.on("foxglove/tf");
        let scene = client.on("foxglove/scene");
        assert_eq!((tf.len(), scene.len()), (1, 1));
        assert_eq!(tf[0].1, 1_010_000_000);
        use prost::Message as _;
        let tf = FrameTransforms::decode(tf[0].2.as_slice()).expect("protobuf");
        // With the remembered truth, the leg update carries the body's frames only.
        assert_eq!(tf.transforms.len(), 24);
        let scene = SceneUpdate::decode(scene[0].2.as_slice()).expect("protobuf");
        let feet = &scene.entities[0].spheres;
        assert!(
            feet.iter().all(|s| s.color.map(|c| c.g) == Some(0.9)),
            "the truth's contacts colour the feet: {feet:?}"
        );
        // The same messages a recording holds: the schema names match the crate's.
        assert_eq!(
            FrameTransforms::get_schema().map(|s| s.name),
            Some("foxglove.FrameTransforms".to_string())
        );
    }

    #[test]
    fn the_view_is_rate_limited_by_stamps() {
        let mut core = LiveCore::new(&LiveConfig {
            scene_rate_hz: 10.0,
            ..LiveConfig::default()
        });
        let mut client = Client::watching(&["foxglove/scene"]);
        // One second of 50 Hz servo states.
        for i in 0..50u64 {
            core.message(
                services::SERVO_STATE,
                &servo(i * 20_000_000),
                0,
                &mut client,
            );
        }
        assert_eq!(client.on("foxglove/scene").len(), 10);
    }

    #[test]
    fn with_no_client_the_subscribers_are_drained_twice_a_second() {
        let mut clock = DrainClock::default();
        const MS: u64 = 1_000_000;
        // 20 ms ticks for two seconds with nobody connected: the first tick, then every 500 ms.
        let drained: Vec<u64> = (0..100u64)
            .map(|i| 1_000 * MS + i * 20 * MS)
            .filter(|&t| clock.due(t, 0))
            .collect();
        assert_eq!(
            drained,
            [1_000, 1_500, 2_000, 2_500].map(|ms| ms * MS).to_vec()
        );
        // A client connects: every tick drains, at once.
        assert!(clock.due(2_520 * MS, 1) && clock.due(2_540 * MS, 2));
        // It leaves: back to the idle period, counted from the last drain.
        assert!(!clock.due(2_560 * MS, 0));
        assert!(clock.due(3_040 * MS, 0));
        // A clock going back drains.
        assert!(clock.due(10 * MS, 0));
    }

    #[test]
    fn without_a_robot_only_the_services_go_out() {
        let mut core = LiveCore::new(&LiveConfig {
            robot: None,
            ..LiveConfig::default()
        });
        let mut client = Client::watching(&["foxglove/tf", services::SERVO_STATE]);
        core.message(services::SERVO_STATE, &servo(5), 0, &mut client);
        assert_eq!(client.got.len(), 1);
        assert_eq!(client.got[0].0, services::SERVO_STATE);
    }
}
