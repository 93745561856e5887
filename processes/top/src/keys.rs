//! What a key does, in the dashboard and in teleop mode (`--teleop`): crossterm's key events in,
//! a [`KeyAction`] out. No terminal here, so every key's meaning is unit-tested.
//!
//! crossterm reports keys, not bytes; the keyboard teleop's core (`hexapod_teleop`) takes the
//! bytes a raw terminal sends, so [`teleop_byte`] translates: a printable ASCII character is its
//! byte (the core lowercases, so Shift does not matter), Ctrl-C is 0x03, Ctrl-D 0x04, Esc 0x1b.
//! Everything else is no byte: arrows, function keys, Enter, Tab, Backspace, characters
//! outside ASCII (a byte of their UTF-8 could alias a teleop key), and any key held with Ctrl
//! (but C and D) or Alt (Ctrl-W is not `w`).
//!
//! In teleop mode `q` is the teleop's turn left and `r` its body up, so the teleop's own quit
//! keys end the session (Ctrl-C, Ctrl-D, Esc: they go to the core, which publishes its stop and
//! says it is over) and Ctrl-L redraws. The dashboard's keys that are no teleop key stay:
//! arrows, `j`/`k`, PgUp/PgDn and Home scroll the fault list, `l` switches the log pane. The
//! teleop's keys (w s a d q e t g r f 1-6 space) never reach the dashboard.

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

/// Entries a PgUp/PgDn scrolls the fault list by.
pub const PAGE: isize = 10;

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyAction {
    /// Nothing.
    None,
    /// End the dashboard (not in teleop mode: there the core decides).
    Quit,
    /// Clear the terminal and draw everything again.
    Clear,
    /// Scroll the fault list by this many entries (positive: older).
    Scroll(isize),
    /// Switch the log pane between its place and the whole lower part of the screen.
    ToggleLogs,
    /// This byte for the keyboard teleop's core.
    Teleop(u8),
}

/// The byte a raw terminal would have sent for `key`, when the teleop's core should see it
/// (see the module doc).
pub fn teleop_byte(key: &KeyEvent) -> Option<u8> {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    let alt = key.modifiers.contains(KeyModifiers::ALT);
    match key.code {
        KeyCode::Esc => Some(0x1b),
        KeyCode::Char(c) if ctrl && !alt => match c.to_ascii_lowercase() {
            'c' => Some(0x03),
            'd' => Some(0x04),
            _ => None,
        },
        KeyCode::Char(c) if !ctrl && !alt && (c.is_ascii_graphic() || c == ' ') => {
            u8::try_from(c).ok()
        }
        _ => None,
    }
}

/// What `key` does; `teleop`: the dashboard drives the robot (`--teleop`).
pub fn action(key: &KeyEvent, teleop: bool) -> KeyAction {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    let plain = !ctrl && !key.modifiers.contains(KeyModifiers::ALT);
    // Both modes: scrolling, the log pane, the redraw on Ctrl-L.
    match key.code {
        KeyCode::Up => return KeyAction::Scroll(-1),
        KeyCode::Down => return KeyAction::Scroll(1),
        KeyCode::PageUp => return KeyAction::Scroll(-PAGE),
        KeyCode::PageDown => return KeyAction::Scroll(PAGE),
        KeyCode::Home => return KeyAction::Scroll(isize::MIN / 2),
        KeyCode::Char('k') if plain => return KeyAction::Scroll(-1),
        KeyCode::Char('j') if plain => return KeyAction::Scroll(1),
        KeyCode::Char('l') if plain => return KeyAction::ToggleLogs,
        KeyCode::Char('l' | 'L') if ctrl => return KeyAction::Clear,
        _ => {}
    }
    if teleop {
        return teleop_byte(key).map_or(KeyAction::None, KeyAction::Teleop);
    }
    match key.code {
        KeyCode::Char('q' | 'Q') | KeyCode::Esc => KeyAction::Quit,
        // Raw mode turns Ctrl-C into a key, not a SIGINT.
        KeyCode::Char('c' | 'C') if ctrl => KeyAction::Quit,
        KeyCode::Char('r') if plain => KeyAction::Clear,
        _ => KeyAction::None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(code: KeyCode) -> KeyEvent {
        KeyEvent::new(code, KeyModifiers::NONE)
    }

    fn with(code: KeyCode, modifiers: KeyModifiers) -> KeyEvent {
        KeyEvent::new(code, modifiers)
    }

    fn ch(c: char) -> KeyEvent {
        key(KeyCode::Char(c))
    }

    #[test]
    fn every_teleop_key_is_its_byte() {
        for c in "wsadqerf123456 ".chars() {
            assert_eq!(teleop_byte(&ch(c)), Some(c as u8), "{c:?}");
        }
        // Shift gives the capital, which the core reads as the key.
        let shifted = with(KeyCode::Char('W'), KeyModifiers::SHIFT);
        assert_eq!(teleop_byte(&shifted), Some(b'W'));
        // Keys the core ignores still go to it as themselves: it decides what they mean.
        assert_eq!(teleop_byte(&ch('z')), Some(b'z'));
    }

    #[test]
    fn the_quit_keys_are_the_bytes_a_raw_terminal_sends() {
        assert_eq!(teleop_byte(&key(KeyCode::Esc)), Some(0x1b));
        let ctrl = KeyModifiers::CONTROL;
        assert_eq!(teleop_byte(&with(KeyCode::Char('c'), ctrl)), Some(0x03));
        assert_eq!(teleop_byte(&with(KeyCode::Char('d'), ctrl)), Some(0x04));
        let ctrl_shift = KeyModifiers::CONTROL | KeyModifiers::SHIFT;
        assert_eq!(
            teleop_byte(&with(KeyCode::Char('C'), ctrl_shift)),
            Some(0x03)
        );
    }

    #[test]
    fn other_keys_are_no_byte() {
        let ctrl = KeyModifiers::CONTROL;
        let alt = KeyModifiers::ALT;
        for k in [
            key(KeyCode::Up),
            key(KeyCode::Left),
            key(KeyCode::PageDown),
            key(KeyCode::Enter),
            key(KeyCode::Tab),
            key(KeyCode::Backspace),
            key(KeyCode::Delete),
            key(KeyCode::F(1)),
            key(KeyCode::Null),
            // Outside ASCII: 'é' as a byte would be 0xe9, 'ŷ' (U+0177) 0x77, a `w`, once truncated.
            ch('é'),
            ch('ŷ'),
            ch('\u{7f}'),
            // Held with Ctrl or Alt: not the letter.
            with(KeyCode::Char('w'), ctrl),
            with(KeyCode::Char('l'), ctrl),
            with(KeyCode::Char(' '), ctrl),
            with(KeyCode::Char('w'), alt),
            with(KeyCode::Char('c'), ctrl | alt),
        ] {
            assert_eq!(teleop_byte(&k), None, "{k:?}");
        }
    }

    #[test]
    fn in_teleop_mode_the_teleop_keys_drive_and_the_dashboard_keeps_its_own() {
        for c in "wsadqerf123456 ".chars() {
            assert_eq!(action(&ch(c), true), KeyAction::Teleop(c as u8), "{c:?}");
        }
        // q, r and Esc are the teleop's: no quit, no redraw from the dashboard itself.
        assert_eq!(action(&key(KeyCode::Esc), true), KeyAction::Teleop(0x1b));
        let ctrl = KeyModifiers::CONTROL;
        assert_eq!(
            action(&with(KeyCode::Char('c'), ctrl), true),
            KeyAction::Teleop(0x03)
        );
        assert_eq!(
            action(&with(KeyCode::Char('d'), ctrl), true),
            KeyAction::Teleop(0x04)
        );
        assert_eq!(
            action(&with(KeyCode::Char('l'), ctrl), true),
            KeyAction::Clear
        );
        assert_eq!(action(&key(KeyCode::Up), true), KeyAction::Scroll(-1));
        assert_eq!(
            action(&key(KeyCode::PageDown), true),
            KeyAction::Scroll(PAGE)
        );
        assert_eq!(action(&ch('j'), true), KeyAction::Scroll(1));
        assert_eq!(action(&ch('l'), true), KeyAction::ToggleLogs);
        assert_eq!(action(&key(KeyCode::F(2)), true), KeyAction::None);
        assert_eq!(
            action(&with(KeyCode::Char('w'), ctrl), true),
            KeyAction::None
        );
    }

    #[test]
    fn without_teleop_nothing_changed_but_the_log_key() {
        let ctrl = KeyModifiers::CONTROL;
        for k in [
            ch('q'),
            ch('Q'),
            key(KeyCode::Esc),
            with(KeyCode::Char('c'), ctrl),
        ] {
            assert_eq!(action(&k, false), KeyAction::Quit, "{k:?}");
        }
        assert_eq!(action(&ch('c'), false), KeyAction::None);
        assert_eq!(action(&ch('w'), false), KeyAction::None);
        assert_eq!(action(&ch(' '), false), KeyAction::None);
        assert_eq!(
            action(&with(KeyCode::Char('d'), ctrl), false),
            KeyAction::None
        );
        assert_eq!(action(&ch('r'), false), KeyAction::Clear);
        assert_eq!(
            action(&with(KeyCode::Char('l'), ctrl), false),
            KeyAction::Clear
        );
        assert_eq!(action(&key(KeyCode::Down), false), KeyAction::Scroll(1));
        assert_eq!(action(&ch('k'), false), KeyAction::Scroll(-1));
        assert_eq!(
            action(&key(KeyCode::PageUp), false),
            KeyAction::Scroll(-PAGE)
        );
        assert!(matches!(action(&key(KeyCode::Home), false), KeyAction::Scroll(n) if n < -1000));
        assert_eq!(action(&ch('l'), false), KeyAction::ToggleLogs);
    }

    #[test]
    fn the_log_key_is_no_teleop_key() {
        let mut t = hexapod_teleop::teleop::Teleop::new();
        for c in [b'l', b'j', b'k'] {
            assert_eq!(
                t.key(c, 0),
                hexapod_teleop::teleop::KeyEffect::Ignored,
                "{}",
                c as char
            );
        }
    }
}
