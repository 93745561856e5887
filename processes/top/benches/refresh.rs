//! One refresh of the dashboard (`cargo bench -p hexapod-top`): a second's worth of messages at
//! the stack's rates fed to the model (50 Hz servo states and foot targets, 22 Hz commands,
//! 100 Hz IMU, eight processes' Diagnostics, see `demo`), then the screen drawn at 80x24 into
//! a `TestBackend`. At the default 4 Hz the process does a quarter of the feeding per refresh,
//! so this over-counts its work; the draw alone is measured too.

use hexapod_top::{Dashboard, demo, render};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn main() {
    divan::main();
}

const S: u64 = 1_000_000_000;

fn terminal() -> Terminal<TestBackend> {
    // A TestBackend cannot fail (its error type is Infallible).
    let Ok(t) = Terminal::new(TestBackend::new(80, 24));
    t
}

/// Feed a second of messages, then draw once.
#[divan::bench]
fn second_of_messages_and_draw(bencher: divan::Bencher) {
    let mut d = demo::walking(10);
    let mut t = terminal();
    let mut second = 10;
    bencher.bench_local(|| {
        demo::feed_second(&mut d, second * S, second);
        second += 1;
        let _ = t.draw(|f| render::render(divan::black_box(&d), f));
    });
}

/// Draw only: what every refresh costs besides the messages.
#[divan::bench]
fn draw_80x24(bencher: divan::Bencher) {
    let d: Dashboard = demo::troubled();
    let mut t = terminal();
    bencher.bench_local(|| {
        let _ = t.draw(|f| render::render(divan::black_box(&d), f));
    });
}

/// Feed only: a second of messages into the model.
#[divan::bench]
fn second_of_messages(bencher: divan::Bencher) {
    let mut d = demo::walking(10);
    let mut second = 10;
    bencher.bench_local(|| {
        demo::feed_second(&mut d, second * S, second);
        second += 1;
    });
}
