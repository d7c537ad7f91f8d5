//! Where the messages of a run go besides the roles: the run directory, the bag recorder,
//! the progress display. A [`Sink`] that fails stops the run with a [`SinkError`].

use std::path::PathBuf;

use crate::bus::BusMessage;
use crate::rundir::RunDirError;

/// Why a sink stopped the run.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// The run directory could not be written.
    #[error(transparent)]
    RunDir(#[from] RunDirError),
    /// The bag could not be written.
    #[error("recording to {}: {source}", bag.display())]
    Record {
        /// The bag directory.
        bag: PathBuf,
        /// The recorder's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A signal (SIGINT, SIGTERM) asked the run to stop.
    #[error("interrupted by a signal")]
    Interrupted,
}

/// Takes every message of a run in bus order; an `Err` stops the run.
pub trait Sink {
    /// Takes one message.
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError>;
}

/// No sink: `None` takes every message and does nothing.
impl<S: Sink> Sink for Option<S> {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        match self {
            Some(s) => s.accept(message),
            None => Ok(()),
        }
    }
}

impl<S: Sink + ?Sized> Sink for &mut S {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        (**self).accept(message)
    }
}

/// Two sinks in order: the second gets a message only if the first took it.
impl<A: Sink, B: Sink> Sink for (A, B) {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        self.0.accept(message)?;
        self.1.accept(message)
    }
}

/// Three sinks in order (see the pair).
impl<A: Sink, B: Sink, C: Sink> Sink for (A, B, C) {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        self.0.accept(message)?;
        self.1.accept(message)?;
        self.2.accept(message)
    }
}

/// Four sinks in order (see the pair).
impl<A: Sink, B: Sink, C: Sink, D: Sink> Sink for (A, B, C, D) {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        self.0.accept(message)?;
        self.1.accept(message)?;
        self.2.accept(message)?;
        self.3.accept(message)
    }
}

/// A sink of a closure ([`from_fn`]).
#[derive(Debug)]
pub struct FnSink<F>(F);

/// A sink that hands every message to `f`.
pub fn from_fn<F>(f: F) -> FnSink<F>
where
    F: FnMut(BusMessage<'_>) -> Result<(), SinkError>,
{
    FnSink(f)
}

impl<F> Sink for FnSink<F>
where
    F: FnMut(BusMessage<'_>) -> Result<(), SinkError>,
{
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        (self.0)(message)
    }
}
