//! One-way relays over upstream's tunnel. Why this exists: iceoryx2's `Link` bridges a service
//! both ways (each bridge holds a local subscriber *and* a local publisher, and moves samples out
//! and in on every propagation), and its only filter, `Link::with_filter`, sees a service's name,
//! not the way it would cross. With that alone a laptop process that publishes servo states (a
//! replay) would feed them into the robot, and the robot's own commands would leave it. So the
//! tunnel backend is wrapped: [`Directional`] hands the link relays that pass a service only the
//! way its allow-list says ([`crate::allow::Direction`]) and drain (drop, counted) what comes the
//! other way, so nothing piles up in the carrier. Everything else (discovery, announcements,
//! resolving, the bytes themselves) is upstream's, unchanged: the messages cross as the
//! `#[repr(C)]` bytes they are, their headers (stamps, origins) untouched.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use iceoryx2::port::event_id::EventId;
use iceoryx2::service::Service;
use iceoryx2_link_backend::relay::{EventRelay, PublishSubscribeRelay, RelayBuilder, RelayFactory};
use iceoryx2_link_backend::service_description::{EventDescription, PublishSubscribeDescription};
use iceoryx2_link_backend::wire::publish_subscribe::{LoanFn, Sample, SampleMut};
use iceoryx2_link_backend::{Announcement, Backend, OnRemote, Reactive, WakeHandle};

use crate::allow::{Direction, Matcher};

/// What the one-way relays passed and refused, for the process's report.
#[derive(Debug, Default)]
pub struct Counts {
    /// Samples and notifications sent to the peer.
    pub sent: Cell<u64>,
    /// Samples and notifications taken from the peer into this host.
    pub received: Cell<u64>,
    /// Samples and notifications that came the wrong way and were dropped.
    pub refused: Cell<u64>,
    /// Inbound services that received samples since [`Counts::take_fresh`] was last called.
    /// The link relays a service's samples and its notifications on separate bridges, in no
    /// set order, so a notification can land before its sample and a reader wakes to nothing;
    /// the shell notifies these services again once the samples are in.
    fresh: RefCell<Vec<String>>,
}

impl Counts {
    /// The inbound services that received samples since the last call.
    pub fn take_fresh(&self) -> Vec<String> {
        std::mem::take(&mut *self.fresh.borrow_mut())
    }

    fn mark_fresh(&self, service: &str) {
        let mut fresh = self.fresh.borrow_mut();
        if !fresh.iter().any(|s| s == service) {
            fresh.push(service.to_string());
        }
    }
}

fn bump(c: &Cell<u64>) {
    c.set(c.get().wrapping_add(1));
}

/// A backend whose relays pass each service one way only.
#[derive(Debug)]
pub struct Directional<B> {
    inner: B,
    matcher: Rc<Matcher>,
    counts: Rc<Counts>,
}

impl<B> Directional<B> {
    /// Wraps `inner`; `matcher` decides each service's way.
    pub fn new(inner: B, matcher: Matcher) -> Self {
        Self {
            inner,
            matcher: Rc::new(matcher),
            counts: Rc::default(),
        }
    }

    /// The counts shared by every relay this backend made.
    pub fn counts(&self) -> Rc<Counts> {
        Rc::clone(&self.counts)
    }
}

impl<S: Service, B: Backend<S>> Backend<S> for Directional<B> {
    type ListError = B::ListError;
    type AnnouncementError = B::AnnouncementError;
    type RemoteId = B::RemoteId;
    type RemoteDescription = B::RemoteDescription;
    type Refusal = B::Refusal;
    type Resolver<'a>
        = B::Resolver<'a>
    where
        Self: 'a;
    type PublishSubscribeRelay = OneWay<B::PublishSubscribeRelay>;
    type EventRelay = OneWay<B::EventRelay>;
    type RelayFactory<'a>
        = Factory<'a, B::RelayFactory<'a>>
    where
        Self: 'a;

    fn generation(&self) -> iceoryx2_bb_elementary::generation::Generation {
        self.inner.generation()
    }

    fn list(&self, on_remote: &mut OnRemote<'_, S, Self>) -> Result<(), Self::ListError> {
        self.inner.list(on_remote)
    }

    fn resolver(&self) -> Self::Resolver<'_> {
        self.inner.resolver()
    }

    fn announce(&mut self, announcement: Announcement<'_>) -> Result<(), Self::AnnouncementError> {
        self.inner.announce(announcement)
    }

    fn relay_factory(&mut self) -> Self::RelayFactory<'_> {
        Factory {
            inner: self.inner.relay_factory(),
            matcher: &self.matcher,
            counts: &self.counts,
        }
    }
}

impl<B: Reactive> Reactive for Directional<B> {
    fn attach(&mut self, wake: WakeHandle) {
        self.inner.attach(wake);
    }
}

/// The relay factory of [`Directional`]: the inner factory's relays, each given its way.
#[derive(Debug)]
pub struct Factory<'a, F> {
    inner: F,
    matcher: &'a Rc<Matcher>,
    counts: &'a Rc<Counts>,
}

impl<'a, F> Factory<'a, F> {
    fn way(&self, service: &str) -> Way {
        Way {
            direction: self.matcher.direction(service),
            counts: Rc::clone(self.counts),
            service: service.to_string(),
        }
    }
}

/// A relay's way and the counts it adds to.
#[derive(Debug, Clone)]
struct Way {
    /// `None`: neither way (the link's filter keeps such services out; a relay made anyway
    /// passes nothing).
    direction: Option<Direction>,
    counts: Rc<Counts>,
    service: String,
}

impl<'f, S: Service, F: RelayFactory<S>> RelayFactory<S> for Factory<'f, F> {
    type RemoteDescription = F::RemoteDescription;
    type PublishSubscribeRelay = OneWay<F::PublishSubscribeRelay>;
    type PublishSubscribeBuilder<'a>
        = Builder<F::PublishSubscribeBuilder<'a>>
    where
        Self: 'a;
    type EventRelay = OneWay<F::EventRelay>;
    type EventBuilder<'a>
        = Builder<F::EventBuilder<'a>>
    where
        Self: 'a;

    fn publish_subscribe<'a>(
        &'a mut self,
        description: PublishSubscribeDescription<'a>,
        remote: &'a Self::RemoteDescription,
    ) -> Self::PublishSubscribeBuilder<'a>
    where
        Self: 'a,
    {
        let way = self.way(description.name().as_str());
        Builder {
            inner: self.inner.publish_subscribe(description, remote),
            way,
        }
    }

    fn event<'a>(
        &'a mut self,
        description: EventDescription<'a>,
        remote: &'a Self::RemoteDescription,
    ) -> Self::EventBuilder<'a>
    where
        Self: 'a,
    {
        let way = self.way(description.name().as_str());
        Builder {
            inner: self.inner.event(description, remote),
            way,
        }
    }
}

/// Builds the inner relay and gives it its way.
#[derive(Debug)]
pub struct Builder<B> {
    inner: B,
    way: Way,
}

impl<R, B: RelayBuilder<Relay = R>> RelayBuilder for Builder<B> {
    type CreationError = B::CreationError;
    type Relay = OneWay<R>;

    fn create(self) -> Result<Self::Relay, Self::CreationError> {
        Ok(OneWay {
            inner: self.inner.create()?,
            way: self.way,
        })
    }
}

/// A relay that passes one way and drains the other.
#[derive(Debug)]
pub struct OneWay<R> {
    inner: R,
    way: Way,
}

impl<R> OneWay<R> {
    fn sends(&self) -> bool {
        self.way.direction == Some(Direction::Outbound)
    }

    fn receives(&self) -> bool {
        self.way.direction == Some(Direction::Inbound)
    }
}

impl<S: Service, R: PublishSubscribeRelay<S>> PublishSubscribeRelay<S> for OneWay<R> {
    type SendError = R::SendError;
    type ReceiveError = R::ReceiveError;

    fn send(&mut self, sample: &Sample<S>) -> Result<(), Self::SendError> {
        if self.sends() {
            self.inner.send(sample)?;
            bump(&self.way.counts.sent);
        } else {
            bump(&self.way.counts.refused);
        }
        Ok(())
    }

    fn receive<LoanError>(
        &mut self,
        loan: &mut LoanFn<'_, S, LoanError>,
    ) -> Result<Option<SampleMut<S>>, Self::ReceiveError> {
        if self.receives() {
            let sample = self.inner.receive(loan)?;
            if sample.is_some() {
                bump(&self.way.counts.received);
                self.way.counts.mark_fresh(&self.way.service);
            }
            return Ok(sample);
        }
        // The wrong way: take what the peer sent and drop it unpublished (a loan dropped goes
        // back to the pool), so the carrier's inbox does not grow.
        while let Some(dropped) = self.inner.receive(loan)? {
            drop(dropped);
            bump(&self.way.counts.refused);
        }
        Ok(None)
    }
}

impl<S: Service, R: EventRelay<S>> EventRelay<S> for OneWay<R> {
    type SendError = R::SendError;
    type ReceiveError = R::ReceiveError;

    fn send(&mut self, id: EventId) -> Result<(), Self::SendError> {
        if self.sends() {
            self.inner.send(id)?;
        }
        Ok(())
    }

    fn receive(&mut self) -> Result<Option<EventId>, Self::ReceiveError> {
        if self.receives() {
            return self.inner.receive();
        }
        while self.inner.receive()?.is_some() {}
        Ok(None)
    }
}
