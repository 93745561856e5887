//! The closed set of message types of the contract, so one type-erased value can carry any of
//! them between the IPC face, the MCAP file, the live view and the report.
//!
//! iceoryx2 services are typed, MCAP and Foxglove channels are bytes: this module is the bridge. Each
//! [`Kind`] knows its iceoryx2 type name (what service discovery reports), its JSON schema and
//! how to decode its JSON back into the `#[repr(C)]` struct. The set is shared-types' table of
//! the messages ([`hexapod_types::for_each_message!`]): a type added there is recorded,
//! shown live, replayed and reported without a change here.

use hexapod_types::Header;
use hexapod_types::catalog::{MESSAGES, MessageInfo};
use serde_json::{Map, Value, json};

macro_rules! kinds {
    ($($name:ident: $ty:ty => $service:expr),* $(,)?) => {
        /// One of the message types of the contract.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Kind { $(
            #[doc = concat!("[`", stringify!($name), "`](hexapod_types::", stringify!($name), ")")]
            $name
        ),* }

        /// A message of any [`Kind`].
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AnyMessage { $(
            #[doc = concat!("A [`", stringify!($name), "`](hexapod_types::", stringify!($name), ").")]
            $name($ty)
        ),* }

        impl Kind {
            /// Every kind.
            pub const ALL: &'static [Kind] = &[$(Kind::$name),*];

            /// The kind's entry in shared-types' table of the messages (name, type name, service).
            pub fn info(self) -> &'static MessageInfo {
                // `Kind` and `MESSAGES` are made from the same table, in the same order.
                &MESSAGES[self as usize]
            }

            /// The Rust type's name without the crate, e.g. `FootTargets` (as in `services::ALL`).
            pub fn short_name(self) -> &'static str {
                self.info().name
            }

            /// The iceoryx2 type name, e.g. `hexapod::FootTargets` (also the MCAP schema name).
            pub fn type_name(self) -> &'static str {
                self.info().type_name
            }

            /// Decodes one JSON message of this kind.
            pub fn decode_json(self, bytes: &[u8]) -> Result<AnyMessage, serde_json::Error> {
                Ok(match self { $(Kind::$name => AnyMessage::$name(serde_json::from_slice::<$ty>(bytes)?)),* })
            }

            /// The default message of this kind, for tools and tests.
            pub fn default_message(self) -> AnyMessage {
                match self { $(Kind::$name => AnyMessage::$name(<$ty>::default())),* }
            }
        }

        impl AnyMessage {
            /// The message's kind.
            pub fn kind(&self) -> Kind {
                match self { $(AnyMessage::$name(_) => Kind::$name),* }
            }

            /// The message's header.
            pub fn header(&self) -> &Header {
                match self { $(AnyMessage::$name(m) => &m.header),* }
            }

            /// The message's header, for writing.
            pub fn header_mut(&mut self) -> &mut Header {
                match self { $(AnyMessage::$name(m) => &mut m.header),* }
            }

            /// The message as JSON (the recording's message encoding).
            pub fn to_json(&self) -> Vec<u8> {
                // Serialising these plain structs cannot fail (no maps with non-string keys, no
                // custom serialisers that error); an empty object keeps the recorder running if
                // that ever changes.
                let r = match self { $(AnyMessage::$name(m) => serde_json::to_vec(m)),* };
                r.unwrap_or_else(|_| b"{}".to_vec())
            }

            /// Like [`AnyMessage::to_json`] but appends to `out` (no allocation per message).
            pub fn write_json(&self, out: &mut Vec<u8>) {
                let r = match self { $(AnyMessage::$name(m) => serde_json::to_writer(&mut *out, m)),* };
                if r.is_err() {
                    out.clear();
                    out.extend_from_slice(b"{}");
                }
            }
        }

        $(impl From<$ty> for AnyMessage {
            fn from(m: $ty) -> Self { AnyMessage::$name(m) }
        })*
    };
}

hexapod_types::for_each_message!(kinds);

impl Kind {
    /// The kind whose iceoryx2 type name is `type_name` (`hexapod::FootTargets`).
    pub fn from_type_name(type_name: &str) -> Option<Kind> {
        Kind::ALL
            .iter()
            .copied()
            .find(|k| k.type_name() == type_name)
    }

    /// The kind whose short name is `name` (`FootTargets`).
    pub fn from_short_name(name: &str) -> Option<Kind> {
        Kind::ALL.iter().copied().find(|k| k.short_name() == name)
    }

    /// The kind a service carries by the table of the messages: a fixed service's type, or
    /// the per-process type of a prefix (`hexapod/diag/*` is Diagnostics). Other services are
    /// found by the type name discovery reports.
    pub fn for_service(service: &str) -> Option<Kind> {
        Kind::ALL
            .iter()
            .copied()
            .find(|k| k.info().carries(service))
    }

    /// The JSON schema (draft 2020-12) of this kind's JSON, derived from the shape serde gives
    /// its default value: floats become `number`, integers `integer`, fixed arrays carry their
    /// length, so a reader (Foxglove's plot panel) knows every field.
    pub fn json_schema(self) -> Value {
        let mut schema = shape_schema(&self.default_message_value());
        if let Value::Object(map) = &mut schema {
            map.insert(
                "$schema".into(),
                json!("https://json-schema.org/draft/2020-12/schema"),
            );
            map.insert("title".into(), json!(self.type_name()));
        }
        schema
    }

    fn default_message_value(self) -> Value {
        serde_json::from_slice(&self.default_message().to_json()).unwrap_or(Value::Null)
    }
}

/// The schema of one JSON value's shape.
fn shape_schema(v: &Value) -> Value {
    match v {
        Value::Null => json!({}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::Number(n) if n.is_f64() => json!({"type": "number"}),
        Value::Number(_) => json!({"type": "integer"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Array(items) => {
            let item = items.first().map(shape_schema).unwrap_or_else(|| json!({}));
            json!({"type": "array", "items": item, "minItems": items.len(), "maxItems": items.len()})
        }
        Value::Object(fields) => {
            let mut props = Map::new();
            for (k, v) in fields {
                props.insert(k.clone(), shape_schema(v));
            }
            let required: Vec<Value> = fields.keys().map(|k| json!(k)).collect();
            json!({"type": "object", "properties": props, "required": required})
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::{BodyTruth, Diagnostics, FootTargets, ImuRaw};

    // `type_name` is unsafe only for implementors; reading it has no safety condition.
    #[allow(unsafe_code)]
    #[test]
    fn type_names_match_iceoryx2() {
        use iceoryx2::prelude::ZeroCopySend;
        assert_eq!(Kind::FootTargets.type_name(), unsafe {
            FootTargets::type_name()
        });
        assert_eq!(Kind::Diagnostics.type_name(), unsafe {
            Diagnostics::type_name()
        });
        assert_eq!(Kind::BodyTruth.type_name(), unsafe {
            BodyTruth::type_name()
        });
        assert_eq!(
            Kind::from_type_name("hexapod::ImuSample"),
            Some(Kind::ImuSample)
        );
        assert_eq!(Kind::from_type_name("other::Thing"), None);
        assert_eq!(Kind::ImuRaw.type_name(), unsafe { ImuRaw::type_name() });
    }

    #[test]
    fn kinds_are_the_table_of_the_messages_in_order() {
        assert_eq!(Kind::ALL.len(), MESSAGES.len());
        for (k, info) in Kind::ALL.iter().zip(MESSAGES) {
            assert_eq!(k.info(), info);
            assert_eq!(format!("{k:?}"), info.name);
            assert_eq!(k.default_message().kind(), *k);
        }
        let raw = ImuRaw {
            mag_fresh: 1,
            ..ImuRaw::default()
        };
        assert_eq!(AnyMessage::from(raw).kind(), Kind::ImuRaw);
    }

    #[test]
    fn every_fixed_service_has_a_kind() {
        for (service, ty) in hexapod_types::services::ALL {
            let k = Kind::for_service(service).expect("kind");
            assert_eq!(k.short_name(), ty);
        }
        assert_eq!(
            Kind::for_service("hexapod/diag/gait"),
            Some(Kind::Diagnostics)
        );
        assert_eq!(
            Kind::for_service(hexapod_types::services::SIM_IMU_RAW),
            Some(Kind::ImuRaw)
        );
        assert_eq!(Kind::for_service("hexapod/unknown"), None);
    }

    #[test]
    fn json_round_trips_every_kind() {
        let mut m = FootTargets::default();
        m.header.seq = 7;
        m.feet_m[2] = [0.1, -0.2, -0.09];
        m.phase[1] = 1;
        let any = AnyMessage::from(m);
        let back = Kind::FootTargets
            .decode_json(&any.to_json())
            .expect("decode");
        assert_eq!(back, any);
        for k in Kind::ALL {
            let d = k.default_message();
            assert_eq!(k.decode_json(&d.to_json()).expect("decode"), d, "{k:?}");
        }
    }

    #[test]
    fn schema_types_floats_integers_and_array_lengths() {
        let s = Kind::FootTargets.json_schema();
        assert_eq!(s["title"], "hexapod::FootTargets");
        let p = &s["properties"];
        assert_eq!(p["body_height_m"]["type"], "number");
        assert_eq!(p["mode"]["type"], "integer");
        assert_eq!(p["feet_m"]["maxItems"], 6);
        assert_eq!(p["feet_m"]["items"]["maxItems"], 3);
        assert_eq!(p["feet_m"]["items"]["items"]["type"], "number");
        assert_eq!(p["header"]["properties"]["stamp_ns"]["type"], "integer");
        assert!(p.get("_pad").is_none());
        let d = Kind::Diagnostics.json_schema();
        assert_eq!(d["properties"]["process"]["type"], "string");
        assert_eq!(d["properties"]["period_max_us"]["type"], "number");
    }

    #[test]
    fn imu_raw_schema_names_every_reading() {
        let s = Kind::ImuRaw.json_schema();
        assert_eq!(s["title"], "hexapod::ImuRaw");
        let p = &s["properties"];
        for field in ["accel_m_s2", "gyro_rad_s", "mag_ut"] {
            assert_eq!(p[field]["type"], "array", "{field}");
            assert_eq!(p[field]["maxItems"], 3, "{field}");
            assert_eq!(p[field]["items"]["type"], "number", "{field}");
        }
        assert_eq!(p["temperature_c"]["type"], "number");
        assert_eq!(p["mag_fresh"]["type"], "integer");
        assert_eq!(p["header"]["properties"]["origin_ns"]["type"], "integer");
        assert!(p.get("_pad").is_none());
        let required: Vec<&str> = s["required"]
            .as_array()
            .map(|r| r.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        assert_eq!(required.len(), 6, "{required:?}");
    }
}
