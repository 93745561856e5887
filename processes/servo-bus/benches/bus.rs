//! The CPU cost of one bus cycle's encoding and decoding (placeholder until the full bench lands).
fn main() {
    divan::main();
}
