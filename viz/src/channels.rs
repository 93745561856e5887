//! One description of every channel the stack shows in Foxglove, for the MCAP writer and the live
//! server alike, so a recording and the live view carry the same topics, encodings and schemas.
//!
//! - A hexapod service: its topic is the service name, its messages JSON (serde's form of the
//!   `#[repr(C)]` struct), its schema the JSON schema of [`Kind::json_schema`] named by the
//!   iceoryx2 type name (`hexapod::FootTargets`), with the type name again as channel metadata.
//! - The 3D view ([`ViewChannel`]): Foxglove's well-known `foxglove.FrameTransforms` and
//!   `foxglove.SceneUpdate` in protobuf, with the schema (a `FileDescriptorSet`) that the
//!   `foxglove` crate ships with its types; this is what Foxglove's own SDK writes.

use std::borrow::Cow;
use std::collections::BTreeMap;

use foxglove::Encode;
use foxglove::messages::{FrameTransforms, SceneUpdate};

use crate::kinds::Kind;
use crate::scene::ViewChannel;

/// The JSON message encoding (MCAP's well-known name).
pub const JSON: &str = "json";
/// The JSON schema encoding (MCAP's well-known name).
pub const JSON_SCHEMA: &str = "jsonschema";
/// The protobuf message and schema encoding (MCAP's well-known name).
pub const PROTOBUF: &str = "protobuf";
/// The channel metadata key that names a service's iceoryx2 payload type.
pub const ICEORYX2_TYPE: &str = "iceoryx2_type";

/// A channel as Foxglove sees it, in an MCAP file or over its WebSocket protocol.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The topic.
    pub topic: String,
    /// How each message is encoded: [`JSON`] or [`PROTOBUF`].
    pub message_encoding: &'static str,
    /// The schema's name.
    pub schema_name: String,
    /// How the schema is encoded: [`JSON_SCHEMA`] or [`PROTOBUF`] (empty: no schema).
    pub schema_encoding: String,
    /// The schema (a JSON schema's text, or a protobuf `FileDescriptorSet`).
    pub schema: Cow<'static, [u8]>,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
}

impl ChannelSpec {
    /// The channel of the hexapod service `topic`, which carries `kind`.
    pub fn service(topic: &str, kind: Kind) -> Self {
        // Serialising a `Value` cannot fail (string keys only).
        let schema = serde_json::to_vec(&kind.json_schema()).unwrap_or_default();
        Self {
            topic: topic.to_string(),
            message_encoding: JSON,
            schema_name: kind.type_name().to_string(),
            schema_encoding: JSON_SCHEMA.to_string(),
            schema: Cow::Owned(schema),
            metadata: BTreeMap::from([(ICEORYX2_TYPE.to_string(), kind.type_name().to_string())]),
        }
    }

    /// The channel of one half of the 3D view.
    pub fn view(channel: ViewChannel) -> Self {
        let schema = match channel {
            ViewChannel::Transforms => <FrameTransforms as Encode>::get_schema(),
            ViewChannel::Scene => <SceneUpdate as Encode>::get_schema(),
        };
        let (schema_encoding, schema) = match schema {
            Some(s) => (s.encoding, s.data),
            // The crate gives every well-known type its schema; without one the channel is still
            // readable by name (Foxglove knows its well-known schemas).
            None => (String::new(), Cow::Borrowed(&[][..])),
        };
        Self {
            topic: channel.topic().to_string(),
            message_encoding: PROTOBUF,
            schema_name: channel.schema_name().to_string(),
            schema_encoding,
            schema,
            metadata: BTreeMap::new(),
        }
    }

    /// The channel a message of `topic` goes on: the 3D view's own topics, or a service's, with
    /// the kind the table of the messages gives it (`None` for a topic of neither).
    pub fn for_topic(topic: &str) -> Option<Self> {
        match ViewChannel::from_topic(topic) {
            Some(v) => Some(Self::view(v)),
            None => Kind::for_service(topic).map(|k| Self::service(topic, k)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::services;

    #[test]
    fn a_service_is_json_with_its_kinds_schema() {
        let c = ChannelSpec::service(services::GAIT_FEET, Kind::FootTargets);
        assert_eq!(c.topic, "hexapod/gait/feet");
        assert_eq!(c.message_encoding, "json");
        assert_eq!(c.schema_name, "hexapod::FootTargets");
        assert_eq!(c.schema_encoding, "jsonschema");
        let schema: serde_json::Value = serde_json::from_slice(&c.schema).expect("JSON");
        assert_eq!(schema, Kind::FootTargets.json_schema());
        assert_eq!(
            c.metadata.get("iceoryx2_type").map(String::as_str),
            Some("hexapod::FootTargets")
        );
    }

    #[test]
    fn the_view_is_protobuf_with_the_crates_descriptors() {
        for (v, name) in [
            (ViewChannel::Transforms, "foxglove.FrameTransforms"),
            (ViewChannel::Scene, "foxglove.SceneUpdate"),
        ] {
            let c = ChannelSpec::view(v);
            assert_eq!(c.topic, v.topic());
            assert_eq!(c.message_encoding, "protobuf");
            assert_eq!(c.schema_encoding, "protobuf");
            assert_eq!(c.schema_name, name);
            // A FileDescriptorSet (field 1, length-delimited: tag byte 0x0a) naming the package.
            assert_eq!(c.schema.first(), Some(&0x0a), "{name}");
            let text = String::from_utf8_lossy(&c.schema);
            assert!(text.contains("foxglove"), "{name}");
            assert!(
                text.contains(name.trim_start_matches("foxglove.")),
                "{name}"
            );
        }
    }

    #[test]
    fn topics_find_their_channel() {
        assert_eq!(
            ChannelSpec::for_topic("foxglove/tf").map(|c| c.schema_name),
            Some("foxglove.FrameTransforms".to_string())
        );
        assert_eq!(
            ChannelSpec::for_topic("hexapod/diag/ik").map(|c| c.schema_name),
            Some("hexapod::Diagnostics".to_string())
        );
        assert_eq!(ChannelSpec::for_topic("elsewhere/thing"), None);
    }
}
