//! Typed publishers and subscriptions that know their topic and log what goes wrong with its
//! name. Publishers are rustdds writers of the node's participant, which can wait for
//! acknowledgments ([`Acknowledged`]).

use std::cell::RefCell;
use std::collections::VecDeque;
use std::marker::PhantomData;
use std::time::Duration;

use ros2_client::dds::rustdds;
use ros2_client::dds::rustdds::mio1;
use sprl_msgs::SprlMessage;

use super::error::TransportError;
use super::raw::{RawPub, RawSub};
use super::sample::RawSample;

/// A typed publisher that knows its topic (see [`Transport::publisher`](super::Transport::publisher)).
pub struct Pub<T: SprlMessage> {
    pub(super) raw: RawPub,
    pub(super) message: PhantomData<fn(T)>,
}

impl<T: SprlMessage> std::fmt::Debug for Pub<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pub")
            .field("topic", &self.raw.topic())
            .finish()
    }
}

impl<T: SprlMessage> Pub<T> {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        self.raw.topic()
    }

    /// Publishes `message`, waiting for room in a full reliable send window; the first sample
    /// goes alone ([`RawPub::publish`]).
    pub fn publish(&self, message: T) -> Result<(), TransportError> {
        let bytes = sprl_msgs::encode(&message).map_err(|e| TransportError::Publish {
            topic: self.raw.topic().to_string(),
            reason: format!("encoding the message: {e}"),
        })?;
        self.raw
            .publish_stamped(RawSample(bytes), Some(rustdds::Timestamp::now()))
    }

    /// Waits until every matched reliable subscription acknowledged everything published, at
    /// most `timeout`; returns whether they did.
    pub fn wait_for_acknowledgments(&self, timeout: Duration) -> Result<bool, TransportError> {
        self.raw.wait_for_acknowledgments(timeout)
    }
}

/// A writer whose matched readers' acknowledgments can be awaited ([`Pub`], [`RawPub`]).
pub trait Acknowledged {
    /// The resolved topic name.
    fn topic(&self) -> &str;
    /// Waits until every matched reliable subscription acknowledged everything published, at
    /// most `timeout`; returns whether they did.
    fn wait_for_acknowledgments(&self, timeout: Duration) -> Result<bool, TransportError>;
}

impl<T: SprlMessage> Acknowledged for Pub<T> {
    fn topic(&self) -> &str {
        Pub::topic(self)
    }
    fn wait_for_acknowledgments(&self, timeout: Duration) -> Result<bool, TransportError> {
        Pub::wait_for_acknowledgments(self, timeout)
    }
}

impl Acknowledged for RawPub {
    fn topic(&self) -> &str {
        RawPub::topic(self)
    }
    fn wait_for_acknowledgments(&self, timeout: Duration) -> Result<bool, TransportError> {
        RawPub::wait_for_acknowledgments(self, timeout)
    }
}

/// A typed subscription that knows its topic: a DDS reader of this node's participant that
/// takes each sample's bytes and decodes them with [`sprl_msgs::decode`], so that a sample
/// that does not decode is refused with the field and byte offset where it broke (not only
/// its topic and type, as ros2-client's subscription says).
pub struct Sub<T: SprlMessage> {
    pub(super) inner: RawSub,
    /// Messages taken from the reader by [`Sub::hold`] and not yet handed out.
    pub(super) held: RefCell<VecDeque<T>>,
}

impl<T: SprlMessage> std::fmt::Debug for Sub<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sub").field("topic", &self.topic()).finish()
    }
}

impl<T: SprlMessage> Sub<T> {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        self.inner.topic()
    }

    /// The next received message, if any (first those [`Sub::hold`] took). A sample that does
    /// not decode as `T` is logged with the topic, the field and the offset, and dropped.
    pub fn try_take(&self) -> Option<T> {
        if let Some(m) = self.held.borrow_mut().pop_front() {
            return Some(m);
        }
        self.take_from_reader()
    }

    fn take_from_reader(&self) -> Option<T> {
        loop {
            let received = self.inner.try_take()?;
            match sprl_msgs::decode::<T>(&received.sample.0) {
                Ok(message) => return Some(message),
                Err(e) => {
                    tracing::warn!(topic = %self.topic(), "dropped a malformed {}: {e}", T::NAME);
                }
            }
        }
    }

    /// All messages received so far.
    pub fn drain(&self) -> Vec<T> {
        std::iter::from_fn(|| self.try_take()).collect()
    }
}

/// A subscription that can take what its reader received into the node's own memory, to hand
/// it out later ([`Sub::hold`]).
pub trait Hold {
    /// Takes every received sample out of the DDS reader's history, so that later samples
    /// (a foreign participant's, say) cannot push it out of a keep-last history while the node
    /// is busy elsewhere, such as in its discovery wait; [`Sub::try_take`] hands them out
    /// first, in order.
    fn hold(&self);
}

impl<T: SprlMessage> Hold for Sub<T> {
    fn hold(&self) {
        while let Some(m) = self.take_from_reader() {
            self.held.borrow_mut().push_back(m);
        }
    }
}

/// Sleeps a little between polls of idle subscriptions: short enough not to matter next to an
/// episode, long enough not to spin a core. For loops whose subscriptions are not all in a
/// [`Wakeup`] (the recorder); the graph's nodes wait on theirs.
pub fn idle() {
    std::thread::sleep(Duration::from_micros(300));
}

/// The longest a node's loop sleeps in [`Wakeup::wait`] when nothing arrives: the bound on
/// how late it notices a stop request or its `max_seconds`.
pub const WAKEUP_CAP: Duration = Duration::from_millis(20);

/// Wakes a node's loop as soon as one of its subscriptions has received a sample, instead of
/// polling them at a fixed interval: rustdds signals every change of a reader's cache on a
/// socket pair that this poll watches. Every subscription given to [`Wakeup::watch`] must be
/// drained (taken until empty) after each [`Wakeup::wait`]: taking reads the signals, and a
/// sample that arrives after the last take signals anew, so none is waited for longer than
/// the wait's timeout even if a signal were missed.
pub struct Wakeup {
    poll: std::cell::RefCell<mio1::Poll>,
    events: std::cell::RefCell<mio1::Events>,
}

impl std::fmt::Debug for Wakeup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Wakeup").finish_non_exhaustive()
    }
}

impl Wakeup {
    /// A poll with nothing to watch yet.
    pub fn new() -> Result<Wakeup, TransportError> {
        let poll = mio1::Poll::new().map_err(|e| TransportError::Wakeup(e.to_string()))?;
        Ok(Wakeup {
            poll: std::cell::RefCell::new(poll),
            events: std::cell::RefCell::new(mio1::Events::with_capacity(16)),
        })
    }

    /// Wakes [`Wakeup::wait`] when `sub` receives a sample.
    pub fn watch<T: SprlMessage>(&self, sub: &mut Sub<T>) -> Result<(), TransportError> {
        self.poll
            .borrow()
            .registry()
            .register(
                &mut sub.inner.reader,
                mio1::Token(0),
                mio1::Interest::READABLE,
            )
            .map_err(|e| TransportError::Wakeup(format!("{}: {e}", sub.topic())))
    }

    /// Returns once a watched subscription has received something since the last drain, or
    /// after `timeout` (at most [`WAKEUP_CAP`]).
    pub fn wait(&self, timeout: Duration) {
        let mut events = self.events.borrow_mut();
        if let Err(e) = self
            .poll
            .borrow_mut()
            .poll(&mut events, Some(timeout.min(WAKEUP_CAP)))
            && e.kind() != std::io::ErrorKind::Interrupted
        {
            // Not expected of epoll; sleeping keeps the loop from spinning, and the next
            // drain takes whatever arrived.
            tracing::warn!("waiting for samples: {e}");
            std::thread::sleep(timeout.min(WAKEUP_CAP));
        }
    }
}
