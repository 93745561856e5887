//! Hot paths of the remote: decoding a second of Commander bytes, mapping a frame, one
//! scenario player tick, and one gamepad report through the gamepad core (a pad sends a few
//! hundred a second). `cargo bench -p hexapod-remote`.

use hexapod_remote::commander::{CommanderFrame, Decoder};
use hexapod_remote::gamepad::GamepadMapping;
use hexapod_remote::gamepad_core::{DeviceSnapshot, GamepadCore, GamepadEvent};
use hexapod_remote::input_event::{InputEvent, RecordLayout};
use hexapod_remote::mapping::{CommanderLink, Mapper, MappingConfig};
use hexapod_remote::scenario::{Player, Scenario};

fn main() {
    divan::main();
}

/// One second of the Commander at 30 Hz with a noise byte between frames.
fn second_of_bytes() -> Vec<u8> {
    let mut v = Vec::new();
    for k in 0..30i8 {
        v.extend_from_slice(&CommanderFrame::new(k, -k, 2 * k, -2 * k, 0x08, 0).raw);
        v.push(0x42);
    }
    v
}

#[divan::bench]
fn decode_one_second(b: divan::Bencher) {
    let bytes = second_of_bytes();
    b.bench_local(|| {
        let mut d = Decoder::new();
        let mut n = 0;
        d.feed(divan::black_box(&bytes), |_| n += 1);
        n
    });
}

#[divan::bench]
fn map_frame(b: divan::Bencher) {
    let mut m = Mapper::new(MappingConfig::default());
    let f = CommanderFrame::new(10, 60, 90, -40, 0x41, 0);
    b.bench_local(|| m.map(divan::black_box(&f)));
}

#[divan::bench]
fn link_feed_and_poll(b: divan::Bencher) {
    let mut l = CommanderLink::new(MappingConfig::default());
    let f = CommanderFrame::new(10, 60, 90, -40, 0x41, 0);
    let mut t = 0u64;
    b.bench_local(|| {
        t += 33_000_000;
        l.feed(divan::black_box(&f.raw), t);
        l.poll(t)
    });
}

#[divan::bench]
fn player_tick(b: divan::Bencher) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/scenarios/demo.toml"
    );
    let Ok(s) = Scenario::load(path) else {
        return;
    };
    let mut p = Player::new(s, 0.05);
    let mut t = 0.0;
    b.bench_local(|| {
        t = (t + 0.01) % 60.0;
        p.tick(t)
    });
}

/// One report of a pad with both sticks moving (four axes and its SYN_REPORT, native records)
/// through the gamepad core: decode, commit, map, gate.
#[divan::bench]
fn gamepad_report(b: divan::Bencher) {
    let mut core = GamepadCore::new(GamepadMapping::default(), RecordLayout::native());
    core.start();
    let snap = DeviceSnapshot::default();
    core.on_event(GamepadEvent::Opened {
        name: "bench",
        snapshot: Some(&snap),
        now_ns: 0,
    });
    // Two reports taken in turn, every one a change (encoded once, outside the measurement).
    let reports: Vec<Vec<u8>> = [12000, 20000]
        .map(|v| {
            RecordLayout::native().encode_all(&[
                InputEvent::abs(0x00, v),
                InputEvent::abs(0x01, -v),
                InputEvent::abs(0x03, v / 2),
                InputEvent::abs(0x04, -v / 2),
                InputEvent::syn(),
            ])
        })
        .into();
    let mut t = 0u64;
    b.bench_local(|| {
        t += 4_000_000;
        core.on_event(GamepadEvent::Bytes {
            bytes: divan::black_box(&reports[(t / 4_000_000 % 2) as usize]),
            now_ns: t,
        })
    });
}
