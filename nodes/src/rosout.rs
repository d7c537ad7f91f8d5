//! The nodes' log records on `/rosout`, as ROS 2 nodes publish them, besides stderr.
//!
//! The project logs through `tracing`. [`RosoutLayer`] is a `tracing_subscriber` layer that
//! hands every event of the sprl crates (targets `sprl*`) that passes the process's filter to
//! the `/rosout` writer ([`RosoutSink`]) of the node the event belongs to, as an
//! `rcl_interfaces/msg/Log` record: the node's logger name (`sprl.update` for `/sprl/update`,
//! rcl's convention: the fully qualified name without the leading `/`, with `.` for `/`), the
//! level (tracing's TRACE and DEBUG as DEBUG), the message with the event's other fields as
//! `key=value`, the source file, module and line.
//!
//! An event belongs to the node whose sink is attached to the thread it is emitted on
//! ([`attach`]): the [`crate::transport::Transport`] attaches its node's sink to the thread that
//! creates it and to the node's spinner thread, so several nodes on threads of one process
//! (`sprl train --transport dds`) each publish their own records. Events of other threads
//! (rustdds' own, a process's main thread before its node exists) go to stderr only, like
//! records logged before a ROS 2 node exists.
//!
//! The writer is QoS-compatible with rcl's `/rosout` profile (reliable, transient-local,
//! keep-last 1000, lifespan 10 s), so `ros2 topic echo /rosout` and rqt_console see the
//! records, and a reader that joins within 10 s still gets the start-up records.

use std::cell::{Cell, RefCell};
use std::fmt::Write as _;
use std::sync::Weak;
use std::time::Duration;

use ros2_client::Publisher;
use ros2_client::builtin_interfaces::Time;
use ros2_client::log::Log;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{QosProfile, ros2::LogLevel};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::Context;

/// The ROS 2 topic of log records.
pub const ROSOUT_TOPIC: &str = "/rosout";

/// History depth of rcl's `/rosout` writers (`rcl_qos_profile_rosout_default`).
pub const ROSOUT_DEPTH: usize = 1000;

/// How long a record stays available to late joiners (rcl's rosout lifespan).
pub const ROSOUT_LIFESPAN: Duration = Duration::from_secs(10);

/// rcl's `/rosout` QoS: reliable, transient-local, keep-last [`ROSOUT_DEPTH`], lifespan
/// [`ROSOUT_LIFESPAN`]. A keep-last writer never waits for room.
pub const fn rosout_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(Duration::ZERO),
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast {
            depth: ROSOUT_DEPTH,
        })
        .lifespan(Some(ROSOUT_LIFESPAN))
}

/// rcl's logger name of a node: `/sprl/update` -> `sprl.update`, `/talker` -> `talker`.
pub fn logger_name(fully_qualified_name: &str) -> String {
    fully_qualified_name
        .trim_start_matches('/')
        .split('/')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join(".")
}

/// A node's `/rosout` writer and logger name.
pub struct RosoutSink {
    publisher: Publisher<Log>,
    name: String,
}

impl std::fmt::Debug for RosoutSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosoutSink")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl RosoutSink {
    /// The sink of the node `fully_qualified_name` writing with `publisher` (a writer of
    /// `/rosout` with [`rosout_qos`]).
    pub fn new(publisher: Publisher<Log>, fully_qualified_name: &str) -> RosoutSink {
        RosoutSink {
            publisher,
            name: logger_name(fully_qualified_name),
        }
    }

    /// The logger name the records carry.
    pub fn logger_name(&self) -> &str {
        &self.name
    }

    fn publish(&self, record: Log) {
        // A failure cannot be logged through tracing (it would come back here); the record is
        // on stderr anyway.
        let _ = self.publisher.publish(record);
    }
}

thread_local! {
    /// The sink of the node this thread works for.
    static SINK: RefCell<Option<Weak<RosoutSink>>> = const { RefCell::new(None) };
    /// Set while this thread publishes a record, so that whatever the DDS layer logs meanwhile
    /// is not forwarded again.
    static BUSY: Cell<bool> = const { Cell::new(false) };
}

/// Restores the thread's previous sink when dropped on the thread it was made on (see
/// [`attach`]).
#[derive(Debug)]
pub struct AttachGuard {
    previous: Option<Weak<RosoutSink>>,
    thread: std::thread::ThreadId,
}

impl Drop for AttachGuard {
    fn drop(&mut self) {
        if std::thread::current().id() == self.thread {
            let previous = self.previous.take();
            SINK.with(|s| *s.borrow_mut() = previous);
        }
    }
}

/// Sends this thread's records to `sink` until the guard is dropped or the sink is gone (the
/// thread holds no strong reference to it).
pub fn attach(sink: Weak<RosoutSink>) -> AttachGuard {
    let previous = SINK.with(|s| s.borrow_mut().replace(sink));
    AttachGuard {
        previous,
        thread: std::thread::current().id(),
    }
}

/// The ROS 2 level of a tracing level.
pub fn ros_level(level: &Level) -> LogLevel {
    match *level {
        Level::ERROR => LogLevel::Error,
        Level::WARN => LogLevel::Warn,
        Level::INFO => LogLevel::Info,
        Level::DEBUG | Level::TRACE => LogLevel::Debug,
    }
}

/// The text of an event: its message, then its other fields as ` key=value`.
#[derive(Debug, Default)]
struct Text {
    message: String,
    fields: String,
}

impl Visit for Text {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message.push_str(value);
        } else {
            let _ = write!(self.fields, " {}={value}", field.name());
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.message, "{value:?}");
        } else {
            let _ = write!(self.fields, " {}={value:?}", field.name());
        }
    }
}

/// The `Log` record of an event.
fn record(name: &str, event: &Event<'_>) -> Log {
    let mut text = Text::default();
    event.record(&mut text);
    let meta = event.metadata();
    Log {
        stamp: Time::now(),
        level: ros_level(meta.level()) as u8,
        name: name.to_string(),
        msg: format!("{}{}", text.message, text.fields),
        file: meta.file().unwrap_or_default().to_string(),
        function: meta.module_path().unwrap_or_default().to_string(),
        line: meta.line().unwrap_or_default(),
    }
}

/// Whether an event of `target` is one of the project's records.
fn is_project_target(target: &str) -> bool {
    target.starts_with("sprl")
}

/// The tracing layer that publishes the project's records on the `/rosout` of their node (see
/// the module documentation). Add it beside the stderr layer, under the same filter.
#[derive(Debug, Clone, Copy, Default)]
pub struct RosoutLayer;

impl<S: Subscriber> tracing_subscriber::Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        if !is_project_target(event.metadata().target()) || BUSY.with(Cell::get) {
            return;
        }
        let Some(sink) = SINK.with(|s| s.borrow().as_ref().and_then(Weak::upgrade)) else {
            return;
        };
        BUSY.with(|b| b.set(true));
        sink.publish(record(&sink.name, event));
        BUSY.with(|b| b.set(false));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn logger_names_follow_rcl() {
        assert_eq!(logger_name("/sprl/update"), "sprl.update");
        assert_eq!(logger_name("/talker"), "talker");
        assert_eq!(logger_name("/a/b/c"), "a.b.c");
    }

    #[test]
    fn levels_map_to_ros() {
        assert_eq!(ros_level(&Level::ERROR) as u8, 40);
        assert_eq!(ros_level(&Level::WARN) as u8, 30);
        assert_eq!(ros_level(&Level::INFO) as u8, 20);
        assert_eq!(ros_level(&Level::DEBUG) as u8, 10);
        assert_eq!(ros_level(&Level::TRACE) as u8, 10);
    }

    #[test]
    fn only_the_projects_targets_are_forwarded() {
        for t in ["sprl_nodes::graph", "sprl", "sprl_core::dual"] {
            assert!(is_project_target(t), "{t}");
        }
        for t in ["rustdds::rtps::writer", "ros2_client::node", "mio"] {
            assert!(!is_project_target(t), "{t}");
        }
    }

    #[test]
    fn an_event_becomes_a_record_with_its_fields() {
        use tracing_subscriber::layer::SubscriberExt;
        #[derive(Default, Clone)]
        struct Capture(Arc<std::sync::Mutex<Vec<Log>>>);
        impl<S: Subscriber> tracing_subscriber::Layer<S> for Capture {
            fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
                self.0.lock().unwrap().push(record("sprl.update", event));
            }
        }
        let capture = Capture::default();
        let subscriber = tracing_subscriber::registry().with(capture.clone());
        tracing::subscriber::with_default(subscriber, || {
            tracing::warn!(iteration = 3, topic = "/sprl/policy", "late by {} ms", 12);
        });
        let logs = capture.0.lock().unwrap();
        assert_eq!(logs.len(), 1);
        let log = &logs[0];
        assert_eq!(log.level, 30);
        assert_eq!(log.name, "sprl.update");
        assert_eq!(log.msg, "late by 12 ms iteration=3 topic=/sprl/policy");
        assert!(log.file.ends_with("rosout.rs"), "{}", log.file);
        assert_eq!(log.function, "sprl_nodes::rosout::tests");
        assert!(log.line > 0);
    }
}
