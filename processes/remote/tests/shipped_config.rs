//! `remote.toml` and `gamepad.toml`, the mapping files shipped next to this crate as examples to
//! copy, must be exactly the built-in defaults (what they say they are), key by key.

use std::path::Path;

use hexapod_remote::gamepad::GamepadMapping;
use hexapod_remote::mapping::MappingConfig;

#[test]
fn the_shipped_example_config_is_the_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("remote.toml");
    let c = MappingConfig::load_or_default(Some(&path));
    assert!(
        matches!(&c, Ok(c) if *c == MappingConfig::default()),
        "{c:?}"
    );
}

#[test]
fn the_shipped_gamepad_mapping_is_the_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("gamepad.toml");
    let m = GamepadMapping::load_or_default(Some(&path));
    assert!(
        matches!(&m, Ok(m) if *m == GamepadMapping::default()),
        "{m:?}"
    );
}
