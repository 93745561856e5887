//! Latency over the link, measured without comparing clocks. Two hosts' CLOCK_MONOTONIC have
//! unrelated zeros, so a message stamped on the laptop and read on the robot says nothing about
//! the time it took. Instead the laptop's link sends a [`LinkProbe`] stamped with its own clock
//! (`hexapod/link/probe`), the robot's link sends it straight back (`hexapod/link/echo`, the
//! laptop's stamp untouched, its own clock's reading added for the record), and the laptop reads
//! its clock again: the round trip is one clock's difference, and one hop is taken as half of it
//! (the two ways run the same code over the same wire). [`ProbeCore`] is that rule as an event
//! core: no clock, no I/O.

use std::collections::VecDeque;

use hexapod_types::catalog::MessageInfo;
use hexapod_types::{Header, Message};
use iceoryx2::prelude::ZeroCopySend;

use crate::allow::{LINK_ECHO, LINK_PROBE, Role};

/// A probe and its echo (the same type on both services).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("hexapod::LinkProbe")]
pub struct LinkProbe {
    /// Common header (the echo carries the probe's stamp as its origin).
    pub header: Header,
    /// The probe's number, from 1.
    pub id: u64,
    /// The laptop's CLOCK_MONOTONIC when it sent the probe, ns.
    pub sent_ns: u64,
    /// The robot's CLOCK_MONOTONIC when it echoed (its own clock: for the record, never compared).
    pub echoed_ns: u64,
}

impl Message for LinkProbe {
    const INFO: MessageInfo = MessageInfo {
        name: "LinkProbe",
        type_name: "hexapod::LinkProbe",
        service: LINK_PROBE,
        size: core::mem::size_of::<LinkProbe>(),
    };

    fn header(&self) -> &Header {
        &self.header
    }

    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

/// What the probe core is told.
#[derive(Debug, Clone, Copy)]
pub enum ProbeEvent {
    /// The probe interval fired at this time (laptop: send a probe).
    Tick {
        /// This host's CLOCK_MONOTONIC, ns.
        now_ns: u64,
    },
    /// A probe arrived (robot: echo it).
    Probe {
        /// The probe.
        probe: LinkProbe,
        /// This host's CLOCK_MONOTONIC at its arrival, ns.
        at_ns: u64,
    },
    /// An echo arrived (laptop: one round trip).
    Echo {
        /// The echo.
        echo: LinkProbe,
        /// This host's CLOCK_MONOTONIC at its arrival, ns.
        at_ns: u64,
    },
}

/// What to publish.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbeOut {
    /// A probe on [`LINK_PROBE`].
    Probe(LinkProbe),
    /// An echo on [`LINK_ECHO`].
    Echo(LinkProbe),
}

impl ProbeOut {
    /// The service this goes on.
    pub fn service(&self) -> &'static str {
        match self {
            Self::Probe(_) => LINK_PROBE,
            Self::Echo(_) => LINK_ECHO,
        }
    }
}

/// Round trips kept for the figures.
const WINDOW: usize = 64;

/// The round-trip figures so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RoundTrips {
    /// Probes sent.
    pub sent: u64,
    /// Echoes that came back for them.
    pub answered: u64,
    /// Median round trip over the last [`WINDOW`] echoes, microseconds.
    pub median_us: f64,
    /// Longest of them, microseconds.
    pub max_us: f64,
}

impl RoundTrips {
    /// One hop, estimated as half the median round trip, microseconds.
    pub fn one_way_us(&self) -> f64 {
        self.median_us / 2.0
    }
}

/// The probe's rules for one host.
#[derive(Debug)]
pub struct ProbeCore {
    role: Role,
    next_id: u64,
    rtts_ns: VecDeque<u64>,
    answered: u64,
}

impl ProbeCore {
    /// The core of a link in `role`.
    pub fn new(role: Role) -> Self {
        Self {
            role,
            next_id: 1,
            rtts_ns: VecDeque::with_capacity(WINDOW),
            answered: 0,
        }
    }

    /// Handles one event; returns what to publish, if anything.
    pub fn handle(&mut self, event: ProbeEvent) -> Option<ProbeOut> {
        match (self.role, event) {
            (Role::Laptop, ProbeEvent::Tick { now_ns }) => {
                let probe = LinkProbe {
                    id: self.next_id,
                    sent_ns: now_ns,
                    ..LinkProbe::default()
                };
                self.next_id += 1;
                Some(ProbeOut::Probe(probe))
            }
            (Role::Robot, ProbeEvent::Probe { probe, at_ns }) => Some(ProbeOut::Echo(LinkProbe {
                header: Header::default(),
                echoed_ns: at_ns,
                ..probe
            })),
            (Role::Laptop, ProbeEvent::Echo { echo, at_ns }) => {
                // Only echoes of probes this core sent, after they were sent, count: a stale
                // echo from a previous run of the laptop's link has an id it never used or a
                // time in its future.
                if echo.id == 0 || echo.id >= self.next_id || at_ns < echo.sent_ns {
                    return None;
                }
                if self.rtts_ns.len() == WINDOW {
                    self.rtts_ns.pop_front();
                }
                self.rtts_ns.push_back(at_ns - echo.sent_ns);
                self.answered += 1;
                None
            }
            _ => None,
        }
    }

    /// The figures so far.
    pub fn round_trips(&self) -> RoundTrips {
        let mut v: Vec<u64> = self.rtts_ns.iter().copied().collect();
        v.sort_unstable();
        let us = |ns: u64| ns as f64 / 1e3;
        RoundTrips {
            sent: self.next_id - 1,
            answered: self.answered,
            median_us: v.get(v.len() / 2).copied().map(us).unwrap_or(0.0),
            max_us: v.last().copied().map(us).unwrap_or(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sent(out: Option<ProbeOut>) -> LinkProbe {
        match out {
            Some(ProbeOut::Probe(p)) => p,
            other => panic!("expected a probe, got {other:?}"),
        }
    }

    #[test]
    fn the_round_trip_is_read_on_one_clock() {
        let mut laptop = ProbeCore::new(Role::Laptop);
        let mut robot = ProbeCore::new(Role::Robot);
        let probe = sent(laptop.handle(ProbeEvent::Tick { now_ns: 1_000_000 }));
        // the robot's clock is far from the laptop's; only the laptop's is subtracted
        let Some(ProbeOut::Echo(echo)) = robot.handle(ProbeEvent::Probe {
            probe,
            at_ns: 9_000_000_000,
        }) else {
            panic!("the robot echoes a probe");
        };
        assert_eq!((echo.id, echo.sent_ns), (probe.id, probe.sent_ns));
        assert_eq!(echo.echoed_ns, 9_000_000_000);
        assert_eq!(
            laptop.handle(ProbeEvent::Echo {
                echo,
                at_ns: 1_600_000
            }),
            None
        );
        let rt = laptop.round_trips();
        assert_eq!((rt.sent, rt.answered), (1, 1));
        assert_eq!(rt.median_us, 600.0);
        assert_eq!(rt.one_way_us(), 300.0);
    }

    #[test]
    fn each_side_answers_only_its_part() {
        let mut robot = ProbeCore::new(Role::Robot);
        assert_eq!(robot.handle(ProbeEvent::Tick { now_ns: 5 }), None);
        let mut laptop = ProbeCore::new(Role::Laptop);
        let probe = LinkProbe {
            id: 1,
            sent_ns: 1,
            ..LinkProbe::default()
        };
        assert_eq!(laptop.handle(ProbeEvent::Probe { probe, at_ns: 2 }), None);
    }

    #[test]
    fn echoes_of_probes_never_sent_are_ignored() {
        let mut laptop = ProbeCore::new(Role::Laptop);
        let p = sent(laptop.handle(ProbeEvent::Tick { now_ns: 100 }));
        let foreign = LinkProbe { id: 7, ..p };
        laptop.handle(ProbeEvent::Echo {
            echo: foreign,
            at_ns: 200,
        });
        // an echo "before" its probe was sent (another run's) is not a round trip
        laptop.handle(ProbeEvent::Echo { echo: p, at_ns: 50 });
        assert_eq!(laptop.round_trips().answered, 0);
        laptop.handle(ProbeEvent::Echo {
            echo: p,
            at_ns: 300,
        });
        assert_eq!(laptop.round_trips().answered, 1);
        assert_eq!(laptop.round_trips().max_us, 0.2);
    }
}
