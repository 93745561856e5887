//! The Zenoh session's configuration from the command line, and the iceoryx2 configuration of
//! the tunnel's node. Zenoh's defaults already work on one LAN: peer mode, listening on a
//! random TCP port on every interface, and multicast scouting (224.0.0.224:7446) to find the
//! other host. Tests and fixed setups pin it: explicit endpoints and multicast off.

use std::path::PathBuf;

use iceoryx2::config::Config;

/// Zenoh's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Talks to other peers directly (the default; two hosts need nothing else).
    Peer,
    /// Connects to one router or peer (`--connect`) and goes through it.
    Client,
}

/// How the session is set up.
#[derive(Debug, Clone, Default)]
pub struct SessionArgs {
    /// Zenoh's mode (`None`: the file's or Zenoh's default, peer).
    pub mode: Option<Mode>,
    /// Endpoints to listen on (`tcp/0.0.0.0:7447`); empty: Zenoh's default.
    pub listen: Vec<String>,
    /// Endpoints to connect to (`tcp/192.168.7.2:7447`).
    pub connect: Vec<String>,
    /// Turns multicast scouting off (then `--connect` must say where the peer is).
    pub no_multicast: bool,
    /// A Zenoh configuration file (JSON5) the flags then override.
    pub config_file: Option<PathBuf>,
}

/// Why the session cannot be configured.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The Zenoh file cannot be read or parsed.
    #[error("cannot load the zenoh configuration {path}: {message}")]
    File {
        /// The file.
        path: String,
        /// Zenoh's message.
        message: String,
    },
    /// A setting (an endpoint most often) was refused by Zenoh.
    #[error(
        "zenoh refused `{key}` = {value}: {message} (endpoints look like tcp/192.168.7.2:7447)"
    )]
    Setting {
        /// The configuration key.
        key: String,
        /// The value given.
        value: String,
        /// Zenoh's message.
        message: String,
    },
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items
        .iter()
        .map(|s| format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\"")))
        .collect();
    format!("[{}]", quoted.join(","))
}

/// The Zenoh configuration for `args`.
pub fn zenoh_config(args: &SessionArgs) -> Result<zenoh::Config, SessionError> {
    let mut config = match &args.config_file {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| SessionError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })?,
        None => zenoh::Config::default(),
    };
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| SessionError::Setting {
                key: key.to_string(),
                value: value.clone(),
                message: e.to_string(),
            })
    };
    if let Some(mode) = args.mode {
        let name = match mode {
            Mode::Peer => "peer",
            Mode::Client => "client",
        };
        set("mode", format!("\"{name}\""))?;
    }
    if !args.listen.is_empty() {
        set("listen/endpoints", json_list(&args.listen))?;
    }
    if !args.connect.is_empty() {
        set("connect/endpoints", json_list(&args.connect))?;
    }
    if args.no_multicast {
        set("scouting/multicast/enabled", "false".to_string())?;
    }
    Ok(config)
}

/// The tunnel node's iceoryx2 configuration: the domain's, with the defaults a mirror is created
/// with set to what `hexapod_types::ipc` opens every service with. The tunnel creates a service
/// that the peer has and this host has not yet (the live view's servo states on the laptop) with
/// these defaults; with iceoryx2's own (2 publishers, no history) the stack's processes could not
/// open it afterwards. The numbers repeat ipc.rs's; the two-host test opens such a mirror with
/// ipc, so a drift fails there.
pub fn tunnel_config(domain_config: &Config) -> Config {
    let mut config = domain_config.clone();
    let ps = &mut config.defaults.publish_subscribe;
    ps.max_publishers = ps.max_publishers.max(4);
    ps.max_subscribers = ps.max_subscribers.max(12);
    ps.max_nodes = ps.max_nodes.max(24);
    ps.subscriber_max_buffer_size = ps.subscriber_max_buffer_size.max(64);
    ps.publisher_history_size = ps.publisher_history_size.max(1);
    let ev = &mut config.defaults.event;
    ev.max_notifiers = ev.max_notifiers.max(8);
    ev.max_listeners = ev.max_listeners.max(16);
    ev.max_nodes = ev.max_nodes.max(24);
    config
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_reach_the_zenoh_configuration() {
        let args = SessionArgs {
            mode: Some(Mode::Client),
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: vec!["tcp/127.0.0.1:7448".into()],
            no_multicast: true,
            config_file: None,
        };
        let c = zenoh_config(&args).unwrap();
        let text = format!("{c}");
        assert!(text.contains("127.0.0.1:7447"), "{text}");
        assert!(text.contains("127.0.0.1:7448"), "{text}");
        assert_eq!(c.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
    }

    #[test]
    fn defaults_leave_zenohs_lan_setup_alone() {
        let c = zenoh_config(&SessionArgs::default()).unwrap();
        assert_ne!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
    }

    #[test]
    fn a_bad_endpoint_is_refused_with_its_key() {
        let args = SessionArgs {
            listen: vec!["not an endpoint".into()],
            ..SessionArgs::default()
        };
        match zenoh_config(&args) {
            Err(SessionError::Setting { key, .. }) => assert_eq!(key, "listen/endpoints"),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn mirrors_are_made_as_the_stack_opens_services() {
        let c = tunnel_config(&Config::default());
        assert!(c.defaults.publish_subscribe.max_publishers >= 4);
        assert!(c.defaults.publish_subscribe.publisher_history_size >= 1);
        assert!(c.defaults.event.max_listeners >= 16);
    }
}
