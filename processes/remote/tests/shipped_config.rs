//! `remote.toml`, the mapping file shipped next to this crate as an example to copy, must be
//! exactly the built-in PhantomX defaults (what it says it is), key by key.

use std::path::Path;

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
