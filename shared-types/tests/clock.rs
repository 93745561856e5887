//! The follower's side of simulated time (hexapod_types::clock), against a plant played by the
//! test: a hello is answered with the follower's phases, a phase is handed out once and
//! answered, a phase published again is answered again without being handed out twice, and
//! the process's stamps follow the clock. Its own test binary: the simulated time it sets is
//! process-wide.

#![allow(clippy::expect_used)]

use hexapod_types::clock::{ClockFollower, ClockMode};
use hexapod_types::ipc::Ipc;
use hexapod_types::time::now_ns;
use hexapod_types::{ClockAck, SimClock, clock_phase, services};

fn clock(tick: u64, phase: u8) -> SimClock {
    SimClock {
        now_ns: 1_000_000_000 + tick * 20_000_000,
        tick,
        period_ns: 20_000_000,
        phase,
        ..SimClock::default()
    }
}

#[test]
fn a_follower_answers_hello_takes_each_phase_once_and_stamps_with_the_clock() {
    let domain = format!("clk{}", std::process::id());
    let plant = Ipc::open("plant", &domain).expect("plant");
    let node = Ipc::open("gait", &domain).expect("follower");
    let mut publish = plant
        .publisher::<SimClock>(services::SIM_CLOCK)
        .expect("clock");
    let follower =
        ClockFollower::new(&node, clock_phase::bit(clock_phase::CONTROL)).expect("follower");
    let acks = plant
        .subscriber::<ClockAck>(&format!("{}gait", services::SIM_ACK_PREFIX))
        .expect("acks");
    let answers = || {
        let mut v = Vec::new();
        acks.drain(|a| v.push((a.tick, a.phase, a.phases, a.seq)))
            .expect("receive");
        v
    };

    publish
        .publish(clock(0, clock_phase::HELLO), 0)
        .expect("send");
    assert!(
        follower.poll().expect("poll").is_none(),
        "hello is not work"
    );
    assert_eq!(
        answers(),
        vec![(
            0,
            clock_phase::HELLO,
            clock_phase::bit(clock_phase::CONTROL),
            0
        )]
    );

    // a phase it does not follow: nothing to do, no answer
    publish
        .publish(clock(0, clock_phase::INPUT), 0)
        .expect("send");
    assert!(follower.poll().expect("poll").is_none());
    assert!(answers().is_empty());

    publish
        .publish(clock(0, clock_phase::CONTROL), 0)
        .expect("send");
    let c = follower.poll().expect("poll").expect("the control phase");
    assert_eq!((c.tick, c.phase), (0, clock_phase::CONTROL));
    assert_eq!(now_ns(), c.now_ns, "stamps follow the clock");
    follower.ack(&c, 7).expect("ack");
    assert_eq!(answers(), vec![(0, clock_phase::CONTROL, 0, 7)]);

    // the plant repeats the phase (it waited 200 ms for somebody): answered again, same seq
    publish
        .publish(clock(0, clock_phase::CONTROL), 0)
        .expect("send");
    assert!(
        follower.poll().expect("poll").is_none(),
        "not handed out twice"
    );
    assert_eq!(answers(), vec![(0, clock_phase::CONTROL, 0, 7)]);

    // the next tick is new work, and moves the stamps on
    publish
        .publish(clock(1, clock_phase::INPUT), 0)
        .expect("send");
    publish
        .publish(clock(1, clock_phase::CONTROL), 0)
        .expect("send");
    let c = follower.poll().expect("poll").expect("tick 1");
    assert_eq!(c.tick, 1);
    assert_eq!(now_ns(), 1_020_000_000);
}

#[test]
fn clock_modes_parse_and_refuse_others() {
    assert_eq!("real".parse::<ClockMode>(), Ok(ClockMode::Real));
    assert_eq!("sim".parse::<ClockMode>(), Ok(ClockMode::Sim));
    for bad in ["", "Sim", "wall", "simulated"] {
        let e = bad.parse::<ClockMode>().expect_err(bad);
        assert!(e.contains("`real` or `sim`"), "{e}");
    }
    assert_eq!(ClockMode::default(), ClockMode::Real);
}
