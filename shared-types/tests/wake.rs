//! A listener iceoryx2 left deaf (its state NOTIFIED over an empty socket: the race described
//! at `hexapod_types::ipc::Woken`) is read again by the rearm interval, and hears again after.
//! The race is made by hand: the notification's datagram is read from the listener's socket
//! behind its back, which is what the listener's own emptying does to a second notification.

#![allow(clippy::expect_used)]

use std::time::{Duration, Instant};

use hexapod_types::SimClock;
use hexapod_types::ipc::{Ipc, REARM_INTERVAL, Svc, Woken};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

fn clock(tick: u64) -> SimClock {
    SimClock {
        tick,
        ..SimClock::default()
    }
}

/// Reads one pending notification's datagram from `listener`'s socket, leaving its state
/// NOTIFIED: deaf.
#[allow(unsafe_code)]
fn make_deaf(listener: &Listener<Svc>) {
    // SAFETY: the descriptor stays the listener's, open and owned by it for the whole call;
    // this only reads one datagram from it, closing nothing.
    let fd =
        unsafe { std::os::fd::BorrowedFd::borrow_raw(listener.file_descriptor().native_handle()) };
    let mut buf = [0u8; 256];
    let n = nix::unistd::read(fd, &mut buf).expect("the notification's datagram");
    assert!(n > 0);
}

/// Runs `ws` for up to `limit`, `on` for each wake; stops once `done`.
fn run_for(
    ws: &WaitSet<Svc>,
    limit: Duration,
    mut on: impl FnMut(&WaitSetAttachmentId<Svc>),
    done: impl Fn() -> bool,
) {
    let start = Instant::now();
    while !done() && start.elapsed() < limit {
        ws.wait_and_process_once_with_timeout(
            |id| {
                on(&id);
                CallbackProgression::Continue
            },
            limit.saturating_sub(start.elapsed()),
        )
        .expect("wait");
    }
}

#[test]
fn a_deaf_listener_is_read_again_within_the_rearm_interval_and_hears_again() {
    let domain = format!("wake{}", std::process::id());
    let ipc = Ipc::open("wake", &domain).expect("ipc");
    let mut publisher = ipc.publisher::<SimClock>("test/wake").expect("publisher");
    let sub = ipc.subscriber::<SimClock>("test/wake").expect("subscriber");
    publisher.publish(clock(1), 0).expect("publish");
    make_deaf(sub.listener());
    publisher.publish(clock(2), 0).expect("publish");
    let ws = ipc.waitset().expect("waitset");
    // the notification alone never wakes for these two: the listener is deaf
    {
        let notified = ws.attach_notification(sub.listener()).expect("attach");
        let mut woke = false;
        run_for(
            &ws,
            3 * REARM_INTERVAL,
            |id| woke |= id.has_event_from(&notified),
            || false,
        );
        assert!(!woke, "the listener heard: the race was not made");
    }
    let got = std::cell::RefCell::new(Vec::new());
    {
        let wake = Woken::attach(&ws, sub.listener()).expect("attach");
        let read = |id: &WaitSetAttachmentId<Svc>| {
            if wake.is(id) {
                sub.drain(|c| got.borrow_mut().push(c.tick)).expect("drain");
            }
        };
        run_for(&ws, 10 * REARM_INTERVAL, read, || !got.borrow().is_empty());
    }
    assert_eq!(*got.borrow(), [1, 2], "read by the rearm interval");
    // heard again: a new message wakes a plain notification
    let notified = ws.attach_notification(sub.listener()).expect("attach");
    publisher.publish(clock(3), 0).expect("publish");
    let read = |id: &WaitSetAttachmentId<Svc>| {
        if id.has_event_from(&notified) {
            sub.drain(|c| got.borrow_mut().push(c.tick)).expect("drain");
        }
    };
    run_for(&ws, 10 * REARM_INTERVAL, read, || got.borrow().len() > 2);
    assert_eq!(*got.borrow(), [1, 2, 3], "deaf again after the rearm");
}
