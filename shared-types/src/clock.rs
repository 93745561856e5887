//! Simulated time for a process set (as ROS's `use_sim_time`): the sim-plant owns the clock and
//! runs the set in lockstep, as fast as the processes allow.
//!
//! Every process that ticks or stamps follows the clock when started with `--clock sim` (or
//! `HEXAPOD_CLOCK=sim`; the launch sets pass `--var clock=sim` down). Each tick of the control
//! period has up to three phases, each published on `hexapod/sim/clock` ([`SimClock`]) and
//! answered by the followers of that phase on their own `hexapod/sim/ack/<process>`
//! ([`ClockAck`]):
//!
//! 1. [`clock_phase::INPUT`]: the remote plays its scenario up to the tick's time (its
//!    simulator events, then its command), the imu fuses the plant's readings of the last step,
//!    the recorder drains every service; each answers when done.
//! 2. The plant applies the simulator events and (services face) publishes the servo states,
//!    then [`clock_phase::CONTROL`]: the gait ticks at the tick's time and answers with the
//!    sequence number of the foot targets it published; the ik answers those with its joint
//!    targets, which the services face applies.
//! 3. [`clock_phase::BUS`], on the wire face only: the servo-bus writes the tick's joint
//!    targets to the emulated servos, reads their states back, publishes them and answers.
//! 4. The plant steps the world exactly one control period and publishes its truth and IMU
//!    readings; the next tick begins.
//!
//! On the services face this is the in-process harness's order (the `tests` crate's
//! `ClosedLoop`), so a set in sim time computes the harness's joint targets exactly; on the wire
//! face the gait ticks on the states the bus read before the last step. Before the first tick the plant publishes
//! [`clock_phase::HELLO`] until every follower it was told of has answered with the phases it
//! answers; a clock message it publishes again (to a follower that restarted, say) is answered
//! again but not acted on twice ([`ClockFollower::poll`]).

use std::cell::{Cell, RefCell};

use crate::ipc::{Ipc, IpcError, Publisher, Subscriber};
use crate::messages::{ClockAck, SimClock, clock_phase};
use crate::services;

/// Which clock a process follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ClockMode {
    /// CLOCK_MONOTONIC, the process's own timers: the robot, and sets in real time.
    #[default]
    Real,
    /// The sim-plant's [`SimClock`], in lockstep.
    Sim,
}

impl std::str::FromStr for ClockMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "real" => Ok(Self::Real),
            "sim" => Ok(Self::Sim),
            other => Err(format!("clock `{other}`: give `real` or `sim`")),
        }
    }
}

/// The environment variable a process reads its clock from when `--clock` is not given.
pub const CLOCK_ENV: &str = "HEXAPOD_CLOCK";

/// A follower of the simulated clock: its subscriber (attach [`ClockFollower::listener`] to the
/// loop's WaitSet) and its answers. Its methods take `&self` (the state is in cells) because the
/// WaitSet's guard keeps the listener borrowed while the loop runs.
#[derive(Debug)]
pub struct ClockFollower {
    clock: Subscriber<SimClock>,
    ack: RefCell<Publisher<ClockAck>>,
    phases: u8,
    last: Cell<Option<(u64, u8)>>,
    last_ack: Cell<Option<ClockAck>>,
}

impl ClockFollower {
    /// Follows the clock of `ipc`'s domain, answering `phases` (a set of
    /// [`clock_phase::bit`]s) on `hexapod/sim/ack/<the process's name>`.
    pub fn new(ipc: &Ipc, phases: u8) -> Result<Self, IpcError> {
        Ok(Self {
            clock: ipc.subscriber(services::SIM_CLOCK)?,
            ack: RefCell::new(ipc.publisher(&format!(
                "{}{}",
                services::SIM_ACK_PREFIX,
                ipc.process()
            ))?),
            phases,
            last: Cell::new(None),
            last_ack: Cell::new(None),
        })
    }

    /// The clock's listener, to wake the loop.
    pub fn listener(&self) -> &iceoryx2::port::listener::Listener<crate::ipc::Svc> {
        self.clock.listener()
    }

    /// Reads the clock: answers a [`clock_phase::HELLO`] at once, and returns the newest phase
    /// this follower answers that it has not seen yet, its simulated time set as the process's
    /// ([`crate::time::set_sim_now`]). The caller does that phase's work, then [`Self::ack`]s it.
    /// A phase published again (the plant repeats a phase nobody answered for a while) is
    /// answered again here, without handing it out twice.
    pub fn poll(&self) -> Result<Option<SimClock>, IpcError> {
        let mut fresh = None;
        let mut repeat = None;
        let mut hello = false;
        self.clock.drain(|c| {
            if c.phase == clock_phase::HELLO {
                hello = true;
            } else if self.phases & clock_phase::bit(c.phase) != 0 {
                if self
                    .last
                    .get()
                    .is_some_and(|(t, p)| (c.tick, c.phase) <= (t, p))
                {
                    repeat = Some(c);
                } else {
                    fresh = Some(c);
                }
            }
        })?;
        if hello {
            self.send(ClockAck {
                phase: clock_phase::HELLO,
                phases: self.phases,
                ..ClockAck::default()
            })?;
        }
        if let Some(c) = fresh {
            self.last.set(Some((c.tick, c.phase)));
            crate::time::set_sim_now(c.now_ns);
            return Ok(Some(c));
        }
        if let Some(c) = repeat
            && let Some(a) = self
                .last_ack
                .get()
                .filter(|a| (a.tick, a.phase) == (c.tick, c.phase))
        {
            self.send(a)?;
        }
        Ok(None)
    }

    /// [`Self::poll`] for a loop: a clock that cannot be read is reported as a fault of `ipc`'s
    /// process (and nothing is handed out), so the loop goes on.
    pub fn next(&self, ipc: &Ipc) -> Option<SimClock> {
        self.poll().unwrap_or_else(|e| {
            ipc.fault(&format!("clock receive: {e}"));
            None
        })
    }

    /// [`Self::ack`] for a loop: a failed answer is reported as a fault of `ipc`'s process.
    pub fn answer(&self, ipc: &Ipc, clock: &SimClock, seq: u64) {
        if let Err(e) = self.ack(clock, seq) {
            ipc.fault(&format!("clock answer: {e}"));
        }
    }

    /// Answers `clock`'s phase: done, having published `seq` (see [`ClockAck::seq`]).
    pub fn ack(&self, clock: &SimClock, seq: u64) -> Result<(), IpcError> {
        let a = ClockAck {
            tick: clock.tick,
            seq,
            phase: clock.phase,
            ..ClockAck::default()
        };
        self.last_ack.set(Some(a));
        self.send(a)
    }

    fn send(&self, ack: ClockAck) -> Result<(), IpcError> {
        self.ack.borrow_mut().publish(ack, 0).map(drop)
    }
}
