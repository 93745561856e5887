//! Prints the README's screen captures, drawn at 80x24 into a `TestBackend`
//! (`cargo run -p hexapod-top --example screen [-- teleop | logs]`): the `demo::troubled`
//! dashboard; with `teleop`, `demo::teleop` (the dashboard with `--teleop` in a run folder);
//! with `logs`, the same after `l` (the log pane in the lower part). The test
//! `the_readme_shows_the_current_screens` checks that README.md holds exactly these.

use hexapod_top::{demo, render};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn main() {
    let d = match std::env::args().nth(1).as_deref() {
        Some("teleop") => demo::teleop(),
        Some("logs") => {
            let mut d = demo::teleop();
            d.toggle_logs();
            d
        }
        _ => demo::troubled(),
    };
    // A TestBackend cannot fail (its error type is Infallible).
    let Ok(mut terminal) = Terminal::new(TestBackend::new(80, 24));
    let Ok(_) = terminal.draw(|f| render::render(&d, f));
    for line in render::screen_text(terminal.backend().buffer()).lines() {
        println!("{}", line.trim_end());
    }
}
