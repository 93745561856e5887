//! One refresh of the dashboard (`cargo bench -p hexapod-top`): a second's worth of messages at
//! the stack's rates fed to the model (50 Hz servo states and foot targets, 22 Hz commands,
//! 100 Hz IMU, eight processes' Diagnostics, see `demo`), then the screen drawn at 80x24 into
//! a `TestBackend`. At the default 4 Hz the process does a quarter of the feeding per refresh,
//! so this over-counts its work; the draw alone is measured too, and with the teleop pane and
//! the log pane. The log tail's poll (on its own thread in the binary) is measured over a run
//! folder of eight logs.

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

/// Draw with the teleop pane (`--teleop`), at 80x24.
#[divan::bench]
fn draw_80x24_teleop(bencher: divan::Bencher) {
    let d: Dashboard = demo::teleop();
    let mut t = terminal();
    bencher.bench_local(|| {
        let _ = t.draw(|f| render::render(divan::black_box(&d), f));
    });
}

/// Draw with the log pane in the lower part (`l`), at 80x24.
#[divan::bench]
fn draw_80x24_logs(bencher: divan::Bencher) {
    let mut d: Dashboard = demo::teleop();
    d.toggle_logs();
    let mut t = terminal();
    bencher.bench_local(|| {
        let _ = t.draw(|f| render::render(divan::black_box(&d), f));
    });
}

/// One poll of a run folder of eight logs: `idle` when nothing was written since the last
/// (a listing and eight stats), else one new line in each.
#[divan::bench(args = ["idle", "a_line_each"])]
fn log_poll(bencher: divan::Bencher, case: &str) {
    use std::io::Write;
    let Ok(dir) = tempfile::tempdir() else {
        return;
    };
    let names = [
        "gait", "ik", "imu", "plant", "recorder", "launch", "console", "extra",
    ];
    let mut files: Vec<std::fs::File> = names
        .iter()
        .filter_map(|n| std::fs::File::create(dir.path().join(format!("{n}.log"))).ok())
        .collect();
    let mut tail = hexapod_top::logtail::LogTail::new(dir.path());
    tail.poll();
    let write = case != "idle";
    bencher.bench_local(|| {
        if write {
            for f in &mut files {
                let _ = f.write_all(b"2025-04-12T09:14:03Z a line of a log, about sixty bytes\n");
            }
        }
        divan::black_box(tail.poll());
    });
}
