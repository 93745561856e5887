//! Prints the README's screen capture: the `demo::troubled` dashboard drawn at 80x24 into a
//! `TestBackend` (`cargo run -p hexapod-top --example screen`). The test
//! `the_readme_shows_the_current_screen` checks that README.md holds exactly this.

use hexapod_top::{demo, render};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn main() {
    let d = demo::troubled();
    // A TestBackend cannot fail (its error type is Infallible).
    let Ok(mut terminal) = Terminal::new(TestBackend::new(80, 24));
    let Ok(_) = terminal.draw(|f| render::render(&d, f));
    for line in render::screen_text(terminal.backend().buffer()).lines() {
        println!("{}", line.trim_end());
    }
}
