//! The DDS side of a node: one `ros2-client` context and node per process, the topics of the
//! graph with their QoS, and typed publishers and subscriptions that log what goes wrong with
//! the topic's name. Subscriptions are ros2-client's; publishers are rustdds writers of the
//! node's participant ([`Transport::publisher`]), which can wait for acknowledgments.
//!
//! `ros2-client` reads neither `ROS_DOMAIN_ID` nor the ROS command line; [`NodeSpec`] carries
//! both, resolved by [`crate::args`] and [`domain_id_from_env`].

use std::marker::PhantomData;
use std::sync::Arc;
use std::time::{Duration, Instant};

use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, Name, Node, NodeName, NodeOptions, ParameterValue, QosProfile, Subscription,
};
use sprl_msgs::SprlMessage;
use sprl_msgs::msg::*;

use ros2_client::dds::rustdds;

use crate::args::Remap;
use crate::entities_info::{Announcer, Endpoint};
use crate::names::{self, NameError};
use crate::rosout::{self, RosoutSink};

/// The namespace of the graph unless `-r __ns:=` says otherwise.
pub const DEFAULT_NAMESPACE: &str = "/sprl";

/// History depth of the per-episode topics: a whole iteration of requests or results (100 for
/// the gate, 50 for the reacher) several times over, for the readers, which keep what they have
/// not yet taken. The graph's writers keep every unacknowledged sample up to [`SEND_WINDOW`]
/// whatever their depth (rustdds's reliable writers retain until acknowledged).
pub const EPISODE_HISTORY: usize = 4096;

/// How long a reliable `publish` waits for room in the send window before it is retried.
const PUBLISH_WAIT: Duration = Duration::from_millis(200);

/// Reliable, volatile, deep history: traffic where every sample matters (episode requests,
/// results, retries).
pub const fn per_episode_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(PUBLISH_WAIT),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: EPISODE_HISTORY,
        })
}

/// Reliable, transient-local, depth 1: the latest state of learning (policy, context
/// distribution, summary, weights), which a late joiner receives at once.
pub const fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(PUBLISH_WAIT),
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// History depth of the context batches: the pre-fill batches the curriculum publishes at once
/// (9 for the gate) and then some, kept for a policy node that joins late.
pub const BATCH_BACKLOG: usize = 64;

/// Reliable, transient-local, the last [`BATCH_BACKLOG`] samples: the context batches, of
/// which several are published at once at the start (the pre-fill) and none may be missed by a
/// policy node that joins late.
pub const fn backlog_qos() -> QosProfile {
    latched_qos().history(History::KeepLast {
        depth: BATCH_BACKLOG,
    })
}

/// Which of the QoS profiles a topic uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// [`per_episode_qos`].
    PerEpisode,
    /// [`latched_qos`].
    Latched,
    /// [`backlog_qos`].
    Backlog,
}

impl Delivery {
    /// The QoS profile.
    pub const fn qos(self) -> QosProfile {
        match self {
            Delivery::PerEpisode => per_episode_qos(),
            Delivery::Latched => latched_qos(),
            Delivery::Backlog => backlog_qos(),
        }
    }
}

/// A topic of the graph: relative name, message type, QoS.
#[derive(Debug)]
pub struct TopicSpec<T> {
    /// The topic name relative to the node's namespace.
    pub name: &'static str,
    /// Its QoS.
    pub delivery: Delivery,
    message: PhantomData<fn() -> T>,
}

impl<T> TopicSpec<T> {
    const fn new(name: &'static str, delivery: Delivery) -> Self {
        TopicSpec {
            name,
            delivery,
            message: PhantomData,
        }
    }
}

/// The contexts of an iteration, curriculum to policy.
pub const CONTEXTS: TopicSpec<ContextBatch> = TopicSpec::new("contexts", Delivery::Backlog);
/// Episodes to execute, policy to environments (and to update, which keeps them with the results).
pub const EPISODE_REQUESTS: TopicSpec<EpisodeRequest> =
    TopicSpec::new("episode_requests", Delivery::PerEpisode);
/// Episode outcomes, environments to update.
pub const EPISODE_RESULTS: TopicSpec<EpisodeResult> =
    TopicSpec::new("episode_results", Delivery::PerEpisode);
/// Episodes the update node still misses, update to policy.
pub const EPISODE_RETRIES: TopicSpec<EpisodeRetry> =
    TopicSpec::new("episode_retries", Delivery::PerEpisode);
/// The context distribution of the next iteration, update to curriculum.
pub const CONTEXT_DISTRIBUTION: TopicSpec<ContextDistribution> =
    TopicSpec::new("context_distribution", Delivery::Latched);
/// The policy of the next iteration, update to policy.
pub const POLICY: TopicSpec<Policy> = TopicSpec::new("policy", Delivery::Latched);
/// What each update found, update to tools.
pub const SUMMARY: TopicSpec<IterationSummary> = TopicSpec::new("summary", Delivery::Latched);
/// The sample weights of each update, update to tools.
pub const WEIGHTS: TopicSpec<Weights> = TopicSpec::new("weights", Delivery::Latched);

/// Something the DDS layer could not do.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// `ROS_DOMAIN_ID` is not a domain id.
    #[error("ROS_DOMAIN_ID={0:?} is not an integer from 0 to 232")]
    DomainId(String),
    /// A node or topic name breaks the naming rules.
    #[error(transparent)]
    Name(#[from] NameError),
    /// `ros2-client` refused to create an entity.
    #[error("creating {what}: {reason}")]
    Create {
        /// What was being created.
        what: String,
        /// `ros2-client`'s message.
        reason: String,
    },
    /// A ROS type name that is not `package/msg/Type`.
    #[error("`{0}` is not a ROS 2 message type name (package/msg/Type)")]
    TypeName(String),
    /// A raw sample whose encapsulation header is not the publisher's byte order.
    #[error(
        "publishing on {topic}: the sample starts with {head:02x?}, not the CDR header of \
         {expected:?} endian samples this publisher sends"
    )]
    RawHeader {
        /// The resolved topic name.
        topic: String,
        /// The sample's first (up to 4) bytes.
        head: Vec<u8>,
        /// The publisher's byte order.
        expected: CdrByteOrder,
    },
    /// A reliable publish did not find room in the send window in time.
    #[error("publishing on {topic}: {reason}")]
    Publish {
        /// The resolved topic name.
        topic: String,
        /// `ros2-client`'s message.
        reason: String,
    },
}

/// The DDS domain from `ROS_DOMAIN_ID` (unset or empty: 0), as ROS 2 reads it.
pub fn domain_id_from_env() -> Result<u16, TransportError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(text) => parse_domain_id(&text),
    }
}

/// Parses a `ROS_DOMAIN_ID` value.
pub fn parse_domain_id(text: &str) -> Result<u16, TransportError> {
    let trimmed = text.trim();
    if trimmed.is_empty() {
        return Ok(0);
    }
    match trimmed.parse::<u16>() {
        Ok(id) if id <= 232 => Ok(id),
        _ => Err(TransportError::DomainId(text.to_string())),
    }
}

/// The function behind a [`ParameterCheck`].
pub type ParameterCheckFn = dyn Fn(&str, &ParameterValue) -> Result<(), String> + Send + Sync;

/// Decides whether a parameter may take a value set through the parameter services:
/// `Err(reason)` refuses it (the caller of `set_parameters` sees the reason).
#[derive(Clone)]
pub struct ParameterCheck(pub Arc<ParameterCheckFn>);

impl std::fmt::Debug for ParameterCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ParameterCheck(..)")
    }
}

/// Who a node is: its name, namespace, remapping rules, domain and declared parameters.
#[derive(Debug, Clone)]
pub struct NodeSpec {
    /// The node's base name (after `__node`).
    pub name: String,
    /// The node's absolute namespace (after `__ns`).
    pub namespace: String,
    /// Remapping rules that apply to this node.
    pub remaps: Vec<Remap>,
    /// The DDS domain.
    pub domain_id: u16,
    /// Parameters to declare, with their initial values (dotted names).
    pub parameters: Vec<(String, ParameterValue)>,
    /// Checks values set through the parameter services; `None` accepts any value.
    pub parameter_check: Option<ParameterCheck>,
}

/// How long dropping a [`Transport`] waits for its spinner thread to end.
const SPINNER_JOIN_TIMEOUT: Duration = Duration::from_secs(2);

/// One process's connection to the graph: its DDS context and its ROS 2 node, whose spinner
/// (discovery, parameter services, rosout) runs on a thread of its own.
///
/// Dropping it shuts down in the order DDS needs: the node (which signals its spinner to
/// stop), then the spinner thread is joined, so that the spinner's readers and writers
/// (discovery, parameter services) are removed while the participant still runs, and only
/// then the context, whose last reference ends the participant. (Dropped the other way round,
/// the spinner is the context's last owner and drops the participant before its own entities,
/// each of which then fails to deregister: rustdds' `Cannot remove Writer/Reader ...
/// Disconnected`.) Publishers and subscriptions made from a transport must be dropped before
/// it, as everywhere in this crate.
pub struct Transport {
    // Lists the raw endpoints under the node; made with the first of them; dropped first.
    announcer: Option<Announcer>,
    // The node's /rosout writer, attached to the creating thread; dropped before the node.
    rosout: Option<(rosout::AttachGuard, Arc<RosoutSink>)>,
    // `None` only while dropping.
    node: Option<Node>,
    spinner: Option<std::thread::JoinHandle<()>>,
    spec: NodeSpec,
    // Kept for the lifetime of the node; dropping its last reference shuts DDS down.
    _context: Context,
}

impl Drop for Transport {
    fn drop(&mut self) {
        drop(self.announcer.take());
        drop(self.rosout.take());
        // Node::drop signals the spinner to stop; it must still be listening, so the signal
        // goes first and the join after.
        let name = self.node.as_ref().map(Node::fully_qualified_name);
        drop(self.node.take());
        let Some(spinner) = self.spinner.take() else {
            return;
        };
        let start = Instant::now();
        while !spinner.is_finished() {
            if start.elapsed() > SPINNER_JOIN_TIMEOUT {
                tracing::warn!(
                    node = name.as_deref().unwrap_or("?"),
                    "the spinner thread did not stop within {SPINNER_JOIN_TIMEOUT:?}; \
                     leaving it behind"
                );
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        if spinner.join().is_err() {
            tracing::warn!(
                node = name.as_deref().unwrap_or("?"),
                "the spinner thread panicked"
            );
        }
    }
}

impl std::fmt::Debug for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Transport")
            .field("spec", &self.spec)
            .finish()
    }
}

/// The node's `/rosout` writer ([`crate::rosout`]), an endpoint of the node.
fn rosout_sink(node: &mut Node) -> Result<RosoutSink, TransportError> {
    let name = Name::parse(rosout::ROSOUT_TOPIC).map_err(|_| NameError {
        name: rosout::ROSOUT_TOPIC.to_string(),
        reason: "rejected by ros2-client",
    })?;
    let qos = rosout::rosout_qos();
    let topic = node
        .create_topic(
            &name,
            ros2_client::MessageTypeName::new("rcl_interfaces", "Log"),
            &qos,
        )
        .map_err(create_error("the /rosout topic"))?;
    let publisher = node
        .create_publisher(&topic, Some(qos))
        .map_err(create_error("the /rosout writer"))?;
    Ok(RosoutSink::new(publisher, &node.fully_qualified_name()))
}

fn create_error(
    what: impl Into<String>,
) -> impl FnOnce(ros2_client::CreateError) -> TransportError {
    let what = what.into();
    move |e| TransportError::Create {
        what,
        reason: e.to_string(),
    }
}

impl Transport {
    /// Joins the domain and creates the node, declaring `spec.parameters` and starting the
    /// standard parameter services.
    pub fn new(spec: NodeSpec) -> Result<Transport, TransportError> {
        names::check_node_name(&spec.name)?;
        names::check_namespace(&spec.namespace)?;
        let joined = Instant::now();
        let participant = rustdds::DomainParticipantBuilder::new(spec.domain_id)
            .build()
            .map_err(|e| TransportError::Create {
                what: format!("a DDS participant in domain {}", spec.domain_id),
                reason: e.to_string(),
            })?;
        // The participants already there learn of ours before any endpoint is announced
        // (discovery::JoinWait says why).
        let waited = crate::settle::wait_to_join(&participant, joined);
        tracing::debug!(
            waited_ms = waited.as_millis() as u64,
            "participant known around"
        );
        let context = Context::from_domain_participant(participant).map_err(create_error(
            format!("a DDS context in domain {}", spec.domain_id),
        ))?;
        // The node's /rosout writer is made below, with rcl's QoS (ros2-client's keeps 1 record).
        let mut options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(true);
        for (name, value) in &spec.parameters {
            options = options.declare_parameter(name, value.clone());
        }
        if let Some(ParameterCheck(check)) = &spec.parameter_check {
            let check = Arc::clone(check);
            options = options.parameter_validator(Box::new(move |name, value| check(name, value)));
        }
        let node_name = NodeName::new(&spec.namespace, &spec.name).map_err(|e| {
            TransportError::Name(NameError {
                name: format!("{}/{}", spec.namespace, spec.name),
                reason: match e {
                    ros2_client::names::NameError::Empty => "empty",
                    _ => "rejected by ros2-client",
                },
            })
        })?;
        let mut node =
            context
                .new_node(node_name, options)
                .map_err(|e| TransportError::Create {
                    what: format!("node {}/{}", spec.namespace, spec.name),
                    reason: format!("{e:?}"),
                })?;
        let rosout = Arc::new(rosout_sink(&mut node)?);
        let rosout_guard = rosout::attach(Arc::downgrade(&rosout));
        let spinner_rosout = Arc::downgrade(&rosout);
        let spinner = node.spinner().map_err(create_error("the node's spinner"))?;
        let fqn = node.fully_qualified_name();
        let spinner = std::thread::Builder::new()
            .name("ros-spinner".into())
            .spawn(move || {
                let _rosout = rosout::attach(spinner_rosout);
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    tracing::error!(node = %fqn, "spinner stopped: {e}");
                }
            })
            .map_err(|e| TransportError::Create {
                what: "the spinner thread".into(),
                reason: e.to_string(),
            })?;
        tracing::info!(
            node = %node.fully_qualified_name(),
            domain = spec.domain_id,
            "joined the graph"
        );
        Ok(Transport {
            announcer: None,
            rosout: Some((rosout_guard, rosout)),
            node: Some(node),
            spinner: Some(spinner),
            spec,
            _context: context,
        })
    }

    fn node(&self) -> &Node {
        self.node
            .as_ref()
            .expect("the node is only taken while dropping")
    }

    fn node_mut(&mut self) -> &mut Node {
        self.node
            .as_mut()
            .expect("the node is only taken while dropping")
    }

    /// The node's fully qualified name (`/sprl/update`).
    pub fn fully_qualified_name(&self) -> String {
        self.node().fully_qualified_name()
    }

    /// The node's DDS participant (for discovery queries, [`crate::settle`]).
    pub fn domain_participant(&self) -> rustdds::DomainParticipant {
        self._context.domain_participant()
    }

    /// The node's specification.
    pub fn spec(&self) -> &NodeSpec {
        &self.spec
    }

    /// The current value of a declared parameter (set at start or through the parameter
    /// services since).
    pub fn parameter(&self, name: &str) -> Option<ParameterValue> {
        self.node().get_parameter(name)
    }

    /// The absolute name `topic` resolves to for this node, after remapping.
    pub fn resolve(&self, topic: &str) -> Result<String, TransportError> {
        Ok(names::resolve_remapped(
            topic,
            &self.spec.namespace,
            &self.spec.name,
            &self.spec.remaps,
        )?)
    }

    fn topic<T: SprlMessage>(
        &mut self,
        spec: &TopicSpec<T>,
    ) -> Result<(String, ros2_client::dds::rustdds::Topic), TransportError> {
        let resolved = self.resolve(spec.name)?;
        let name = Name::parse(&resolved).map_err(|_| NameError {
            name: resolved.clone(),
            reason: "rejected by ros2-client",
        })?;
        let topic = self
            .node_mut()
            .create_topic(&name, T::message_type_name(), &spec.delivery.qos())
            .map_err(create_error(format!("topic {resolved}")))?;
        Ok((resolved, topic))
    }

    /// A publisher on `spec`'s topic with `spec`'s QoS: a DDS writer of this node's participant
    /// that sends the message's CDR little-endian bytes ([`sprl_msgs::encode`]), listed under
    /// the node like [`Self::raw_publisher`], with a send window of [`SEND_WINDOW`]. It is a rustdds writer rather than a ros2-client
    /// publisher so that a node can wait for its readers' acknowledgments before it exits
    /// ([`Pub::wait_for_acknowledgments`]); ros2-client's publisher does not offer that.
    pub fn publisher<T: SprlMessage>(
        &mut self,
        spec: &TopicSpec<T>,
    ) -> Result<Pub<T>, TransportError> {
        let raw = self.raw_writer(
            spec.name,
            &T::ros_type_name(),
            &spec.delivery.qos(),
            CdrByteOrder::Little,
            Some(SEND_WINDOW),
        )?;
        Ok(Pub {
            raw,
            message: PhantomData,
        })
    }

    /// A subscription to `spec`'s topic with `spec`'s QoS.
    pub fn subscription<T: SprlMessage>(
        &mut self,
        spec: &TopicSpec<T>,
    ) -> Result<Sub<T>, TransportError> {
        let (resolved, topic) = self.topic(spec)?;
        let inner = self
            .node_mut()
            .create_subscription(&topic, Some(spec.delivery.qos()))
            .map_err(create_error(format!("a subscription to {resolved}")))?;
        self.node_endpoints_changed();
        Ok(Sub {
            inner,
            topic: resolved,
        })
    }

    /// Sets parameters of another node through its standard `set_parameters` service
    /// (`rcl_interfaces/srv/SetParameters`), as `ros2 param set` does; returns one result per
    /// parameter (`Err(reason)` when the node refused the value). Requests are repeated until
    /// the service answers or `timeout` passes.
    pub fn set_remote_parameters(
        &mut self,
        node: &str,
        parameters: Vec<(String, ParameterValue)>,
        timeout: Duration,
    ) -> Result<Vec<Result<(), String>>, TransportError> {
        use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
        let service = format!("{}/set_parameters", node.trim_end_matches('/'));
        let name = Name::parse(&service).map_err(|_| NameError {
            name: service.clone(),
            reason: "rejected by ros2-client",
        })?;
        let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
        let client = self
            .node_mut()
            .create_client::<SetParametersRequest, SetParametersResponse>(
                ros2_client::ServiceMapping::Enhanced,
                &name,
                &ros2_client::ServiceTypeName::new("rcl_interfaces", "SetParameters"),
                qos.clone(),
                qos,
            )
            .map_err(create_error(format!("a client of {service}")))?;
        self.node_endpoints_changed();
        let request = SetParametersRequest {
            parameter: parameters
                .into_iter()
                .map(|(name, value)| ros2_client::Parameter { name, value }.into())
                .collect(),
        };
        // Requests are repeated until the service is matched; only answers to this call's
        // requests count (another client's answers travel on the same reply topic).
        let mut sent = Vec::new();
        let start = Instant::now();
        while start.elapsed() < timeout {
            match client.send_request(request.clone()) {
                Ok(id) => sent.push(id),
                Err(_) => {
                    std::thread::sleep(Duration::from_millis(100));
                    continue;
                }
            }
            let attempt = Instant::now();
            while attempt.elapsed() < Duration::from_millis(500) {
                match client.receive_response() {
                    Ok(Some((id, response))) if sent.contains(&id) => {
                        return Ok(response
                            .results
                            .into_iter()
                            .map(|r| if r.successful { Ok(()) } else { Err(r.reason) })
                            .collect());
                    }
                    Ok(Some(_)) => {}
                    Ok(None) => std::thread::sleep(Duration::from_millis(10)),
                    Err(e) => tracing::warn!(service = %service, "bad response: {e}"),
                }
            }
        }
        Err(TransportError::Publish {
            topic: service,
            reason: format!("no response within {timeout:?}"),
        })
    }

    /// Number of matched subscriptions of a publisher.
    pub fn subscription_count<T: SprlMessage>(&self, publisher: &Pub<T>) -> usize {
        publisher.raw.subscription_count()
    }

    /// Number of matched publishers of a subscription.
    pub fn publisher_count<T: SprlMessage>(&self, subscription: &Sub<T>) -> usize {
        use futures::FutureExt;
        // As in `subscription_count`.
        if subscription
            .inner
            .wait_for_publisher(self.node())
            .now_or_never()
            .is_none()
        {
            return 0;
        }
        subscription.inner.get_publisher_count(self.node())
    }

    /// Waits until `publisher` has at least `count` matched subscriptions, `timeout` passes,
    /// or `stop()` returns true (asked every poll).
    pub fn wait_for_subscriptions<T: SprlMessage>(
        &self,
        publisher: &Pub<T>,
        count: usize,
        timeout: Duration,
        stop: &dyn Fn() -> bool,
    ) -> MatchWait {
        let start = Instant::now();
        while self.subscription_count(publisher) < count {
            if stop() {
                return MatchWait::Stopped;
            }
            if start.elapsed() > timeout {
                return MatchWait::TimedOut;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        MatchWait::Matched
    }
}

/// How [`Transport::wait_for_subscriptions`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatchWait {
    /// The publisher has the subscriptions asked for.
    Matched,
    /// The timeout passed first.
    TimedOut,
    /// The stop condition held first.
    Stopped,
}

/// The unacknowledged samples a graph writer may hold before a write waits for
/// acknowledgments (RESOURCE_LIMITS max_samples; rustdds's default is 8192). A reliable
/// reader slower than the graph (an rclpy tool, about 2000 samples a second) falls behind by
/// up to a whole run's per-episode samples (35,900 for gate-precision); the writer keeps them
/// for it, so that it neither loses them nor slows the run. Acknowledged samples are dropped,
/// so with readers that keep up the writer holds few.
const SEND_WINDOW: i32 = 1 << 17;

/// How long a publisher waits for the acknowledgments of its first sample ([`RawPub::publish`]).
pub const FIRST_ACK_TIMEOUT: Duration = Duration::from_secs(5);

/// A typed publisher that knows its topic (see [`Transport::publisher`]).
pub struct Pub<T: SprlMessage> {
    raw: RawPub,
    message: PhantomData<fn(T)>,
}

impl<T: SprlMessage> std::fmt::Debug for Pub<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pub")
            .field("topic", &self.raw.topic)
            .finish()
    }
}

/// How many times a reliable publish that finds the send window full is retried (each waits
/// [`PUBLISH_WAIT`]) before it counts as failed.
const PUBLISH_ATTEMPTS: usize = 50;

impl<T: SprlMessage> Pub<T> {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        self.raw.topic()
    }

    /// Publishes `message`, waiting for room in a full reliable send window; the first sample
    /// goes alone ([`RawPub::publish`]).
    pub fn publish(&self, message: T) -> Result<(), TransportError> {
        let bytes = sprl_msgs::encode(&message).map_err(|e| TransportError::Publish {
            topic: self.raw.topic.clone(),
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

/// A typed subscription that knows its topic.
pub struct Sub<T: SprlMessage> {
    inner: Subscription<T>,
    topic: String,
}

impl<T: SprlMessage> std::fmt::Debug for Sub<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sub").field("topic", &self.topic).finish()
    }
}

impl<T: SprlMessage> Sub<T> {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The next received message, if any. A sample that does not decode as `T` is logged with
    /// the topic and dropped.
    pub fn try_take(&self) -> Option<T> {
        loop {
            match self.inner.take() {
                Ok(Some((message, _info))) => return Some(message),
                Ok(None) => return None,
                Err(e) => {
                    tracing::warn!(topic = %self.topic, "dropped a malformed {}: {e}", T::NAME);
                }
            }
        }
    }

    /// All messages received so far.
    pub fn drain(&self) -> Vec<T> {
        std::iter::from_fn(|| self.try_take()).collect()
    }
}

/// Sleeps a little between polls of idle subscriptions: short enough not to matter next to an
/// episode, long enough not to spin a core.
pub fn idle() {
    std::thread::sleep(Duration::from_micros(300));
}

// ---------------------------------------------------------------------------------------------
// Pre-serialized samples: any topic published or received as its CDR bytes, through rustdds
// directly (ros2-client's typed publishers and subscriptions encode and decode on their own).
// ---------------------------------------------------------------------------------------------

/// A serialized sample as rosbag2 stores it: the 4-byte CDR encapsulation header (`00 01 00 00`
/// little-endian, `00 00 00 00` big-endian) followed by the CDR body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample(pub Vec<u8>);

/// The byte order a CDR sample's encapsulation header announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CdrByteOrder {
    /// `00 01`: CDR little-endian.
    Little,
    /// `00 00`: CDR big-endian.
    Big,
}

impl CdrByteOrder {
    /// The byte order of `sample` (header included), if its first two bytes are plain CDR.
    pub fn of(sample: &[u8]) -> Option<CdrByteOrder> {
        match sample.get(..2) {
            Some([0x00, 0x01]) => Some(CdrByteOrder::Little),
            Some([0x00, 0x00]) => Some(CdrByteOrder::Big),
            _ => None,
        }
    }
}

/// The rustdds serializer adapter of raw little-endian samples: the body is sent as it is and
/// rustdds writes the encapsulation header (with zero options, as RTPS 2.3 asks of senders).
#[derive(Debug)]
pub struct RawLittleEndian;

/// Like [`RawLittleEndian`], for big-endian samples.
#[derive(Debug)]
pub struct RawBigEndian;

fn raw_body(sample: &RawSample) -> rustdds::bytes::Bytes {
    rustdds::bytes::Bytes::copy_from_slice(sample.0.get(4..).unwrap_or_default())
}

impl rustdds::no_key::SerializerAdapter<RawSample> for RawLittleEndian {
    type Error = std::convert::Infallible;

    fn output_encoding() -> rustdds::RepresentationIdentifier {
        rustdds::RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawSample) -> Result<rustdds::bytes::Bytes, Self::Error> {
        Ok(raw_body(value))
    }
}

impl rustdds::no_key::SerializerAdapter<RawSample> for RawBigEndian {
    type Error = std::convert::Infallible;

    fn output_encoding() -> rustdds::RepresentationIdentifier {
        rustdds::RepresentationIdentifier::CDR_BE
    }

    fn to_bytes(value: &RawSample) -> Result<rustdds::bytes::Bytes, Self::Error> {
        Ok(raw_body(value))
    }
}

/// The rustdds deserializer adapter that keeps a received sample as its bytes: the
/// representation identifier the sample arrived with, two zero option bytes, the body.
#[derive(Debug)]
pub struct RawAdapter;

/// [`RawAdapter`]'s decoder.
#[derive(Debug, Clone, Copy)]
pub struct RawDecoder;

const RAW_ENCODINGS: [rustdds::RepresentationIdentifier; 2] = [
    rustdds::RepresentationIdentifier::CDR_LE,
    rustdds::RepresentationIdentifier::CDR_BE,
];

impl rustdds::no_key::DeserializerAdapter<RawSample> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [rustdds::RepresentationIdentifier] {
        &RAW_ENCODINGS
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl<'de> rustdds::no_key::Decode<'de, RawSample> for RawDecoder {
    type Error = std::convert::Infallible;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: rustdds::RepresentationIdentifier,
    ) -> Result<RawSample, Self::Error> {
        let mut data = Vec::with_capacity(input_bytes.len() + 4);
        data.extend_from_slice(&encoding.to_bytes());
        data.extend_from_slice(&[0, 0]);
        data.extend_from_slice(input_bytes);
        Ok(RawSample(data))
    }
}

impl rustdds::no_key::DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// A ROS 2 message type name `pkg/msg/Type` as ros2-client's [`MessageTypeName`].
///
/// [`MessageTypeName`]: ros2_client::MessageTypeName
pub fn message_type_name(ros_type: &str) -> Result<ros2_client::MessageTypeName, TransportError> {
    match ros_type.split('/').collect::<Vec<_>>().as_slice() {
        [package, "msg", name] if !package.is_empty() && !name.is_empty() => {
            Ok(ros2_client::MessageTypeName::new(package, name))
        }
        _ => Err(TransportError::TypeName(ros_type.to_string())),
    }
}

/// The ROS 2 topic name of a DDS topic name (`rt/sprl/policy` -> `/sprl/policy`); `None` for
/// DDS topics that are not ROS topics (services `rq/`, `rr/`, `ros_discovery_info`, ...).
pub fn ros_topic_from_dds(dds_name: &str) -> Option<String> {
    dds_name
        .strip_prefix("rt/")
        .filter(|rest| !rest.is_empty())
        .map(|rest| format!("/{rest}"))
}

/// The ROS 2 type name of a DDS type name (`sprl_msgs::msg::dds_::Policy_` ->
/// `sprl_msgs/msg/Policy`); `None` if it does not follow the ROS 2 mapping.
pub fn ros_type_from_dds(dds_type: &str) -> Option<String> {
    let parts: Vec<&str> = dds_type.split("::").collect();
    match parts.as_slice() {
        [package, kind, "dds_", name] if !package.is_empty() => {
            let name = name.strip_suffix('_').filter(|n| !n.is_empty())?;
            Some(format!("{package}/{kind}/{name}"))
        }
        _ => None,
    }
}

/// A writer of another participant, found by DDS discovery.
#[derive(Debug, Clone)]
pub struct DiscoveredWriter {
    /// Its GUID, as text (to tell writers apart).
    pub guid: String,
    /// The ROS 2 topic name (`/sprl/policy`).
    pub topic: String,
    /// The ROS 2 type name (`sprl_msgs/msg/Policy`).
    pub type_name: String,
    /// The QoS it offers. DDS discovery does not carry the history: it is reported as
    /// keep-last 1 and must not be relied upon.
    pub qos: QosProfile,
}

/// A publisher of pre-serialized samples (see [`RawSample`]) that knows its topic.
pub struct RawPub {
    writer: RawWriter,
    topic: String,
    order: CdrByteOrder,
    matched: std::cell::Cell<i32>,
    /// Whether the first sample is still to be published (and acknowledged alone).
    first: std::cell::Cell<bool>,
}

enum RawWriter {
    Little(rustdds::no_key::DataWriter<RawSample, RawLittleEndian>),
    Big(rustdds::no_key::DataWriter<RawSample, RawBigEndian>),
}

impl std::fmt::Debug for RawPub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawPub")
            .field("topic", &self.topic)
            .field("order", &self.order)
            .finish()
    }
}

impl RawPub {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Matched subscriptions (of any participant), from the writer's status events.
    pub fn subscription_count(&self) -> usize {
        use rustdds::{DataWriterStatus, StatusEvented};
        loop {
            let status = match &self.writer {
                RawWriter::Little(w) => w.try_recv_status(),
                RawWriter::Big(w) => w.try_recv_status(),
            };
            match status {
                Some(DataWriterStatus::PublicationMatched { current, .. }) => {
                    self.matched.set(current.count());
                }
                Some(_) => {}
                None => break,
            }
        }
        self.matched.get().max(0) as usize
    }

    /// Waits until at least `count` subscriptions are matched, or `timeout` passes; returns
    /// whether they are.
    pub fn wait_for_subscriptions(&self, count: usize, timeout: Duration) -> bool {
        let start = Instant::now();
        while self.subscription_count() < count {
            if start.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        true
    }

    /// Publishes `sample` (header and body), waiting for room in a full reliable send window.
    /// The header must announce this publisher's byte order.
    ///
    /// The first sample goes alone: the publisher waits up to [`FIRST_ACK_TIMEOUT`] for every
    /// matched reader to acknowledge it before it publishes more. A Cyclone DDS reader
    /// (rmw_cyclonedds, PyPI `cyclonedds`) that has had no heartbeat of a RustDDS writer, which
    /// sends none before its first sample, loses a block of the first burst for good although
    /// the writer sees it acknowledged (README, "Not done yet"); after an acknowledged first
    /// sample it is in step with the writer and a later loss is repaired.
    pub fn publish(&self, sample: RawSample) -> Result<(), TransportError> {
        self.publish_stamped(sample, None)
    }

    /// [`Self::publish`] with the sample's source timestamp (as ros2-client's publishers
    /// send the time of writing), or none.
    fn publish_stamped(
        &self,
        sample: RawSample,
        source_timestamp: Option<rustdds::Timestamp>,
    ) -> Result<(), TransportError> {
        if CdrByteOrder::of(&sample.0) != Some(self.order) || sample.0.len() < 4 {
            return Err(TransportError::RawHeader {
                topic: self.topic.clone(),
                head: sample.0.iter().take(4).copied().collect(),
                expected: self.order,
            });
        }
        let mut sample = sample;
        let mut attempts = 0;
        loop {
            let written = match &self.writer {
                RawWriter::Little(w) => w.write(sample, source_timestamp),
                RawWriter::Big(w) => w.write(sample, source_timestamp),
            };
            match written {
                Ok(()) => break,
                Err(rustdds::dds::WriteError::WouldBlock { data }) => {
                    attempts += 1;
                    if attempts == PUBLISH_ATTEMPTS {
                        return Err(TransportError::Publish {
                            topic: self.topic.clone(),
                            reason: format!(
                                "the send window stayed full for {PUBLISH_ATTEMPTS} attempts"
                            ),
                        });
                    }
                    tracing::debug!(topic = %self.topic, "send window full, retrying");
                    sample = data;
                }
                Err(e) => {
                    return Err(TransportError::Publish {
                        topic: self.topic.clone(),
                        reason: e.to_string(),
                    });
                }
            }
        }
        if self.first.replace(false) && !self.wait_for_acknowledgments(FIRST_ACK_TIMEOUT)? {
            tracing::warn!(
                topic = %self.topic,
                "first sample not acknowledged within {FIRST_ACK_TIMEOUT:?}; going on"
            );
        }
        Ok(())
    }

    /// Waits until every matched reliable subscription acknowledged everything published, at
    /// most `timeout`; returns whether they did.
    pub fn wait_for_acknowledgments(&self, timeout: Duration) -> Result<bool, TransportError> {
        let outcome = match &self.writer {
            RawWriter::Little(w) => w.wait_for_acknowledgments(timeout),
            RawWriter::Big(w) => w.wait_for_acknowledgments(timeout),
        };
        outcome.map_err(|e| TransportError::Publish {
            topic: self.topic.clone(),
            reason: format!("waiting for acknowledgments: {e}"),
        })
    }
}

/// A subscription that hands out samples as their bytes (see [`RawSample`]).
pub struct RawSub {
    reader: rustdds::no_key::SimpleDataReader<RawSample, RawAdapter>,
    topic: String,
}

impl std::fmt::Debug for RawSub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawSub")
            .field("topic", &self.topic)
            .finish()
    }
}

/// A received raw sample with its times.
#[derive(Debug, Clone)]
pub struct RawReceived {
    /// Header and body.
    pub sample: RawSample,
    /// The writer's source timestamp, nanoseconds since the Unix epoch, if it sent one.
    pub source_time_ns: Option<u64>,
    /// The writer's GUID, as text.
    pub writer: String,
}

/// Nanoseconds since the Unix epoch of an RTPS timestamp (seconds and 2^-32 fractions).
fn timestamp_ns(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let seconds = ticks >> 32;
    let fraction = ticks & 0xffff_ffff;
    seconds * 1_000_000_000 + ((fraction * 1_000_000_000) >> 32)
}

impl RawSub {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The next received sample, if any. A sample rustdds cannot hand out is logged with the
    /// topic and dropped.
    pub fn try_take(&self) -> Option<RawReceived> {
        self.reader.drain_read_notifications();
        loop {
            match self.reader.try_take_one() {
                Ok(Some(change)) => {
                    let source_time_ns = change
                        .source_timestamp()
                        .filter(|t| *t != rustdds::Timestamp::INVALID)
                        .map(timestamp_ns);
                    return Some(RawReceived {
                        source_time_ns,
                        writer: format!("{:?}", change.writer_guid),
                        sample: change.into_value(),
                    });
                }
                Ok(None) => return None,
                Err(e) => tracing::warn!(topic = %self.topic, "dropped an unreadable sample: {e}"),
            }
        }
    }

    /// All samples received so far.
    pub fn drain(&self) -> Vec<RawReceived> {
        std::iter::from_fn(|| self.try_take()).collect()
    }
}

impl Transport {
    /// The DDS topic for a raw publisher or subscription: `topic` resolved for this node.
    fn raw_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<(String, rustdds::Topic), TransportError> {
        let resolved = self.resolve(topic)?;
        let name = Name::parse(&resolved).map_err(|_| NameError {
            name: resolved.clone(),
            reason: "rejected by ros2-client",
        })?;
        let dds_topic = self
            .node_mut()
            .create_topic(&name, message_type_name(type_name)?, qos)
            .map_err(create_error(format!("topic {resolved}")))?;
        Ok((resolved, dds_topic))
    }

    /// A publisher of pre-serialized samples of `byte_order` on `topic` (resolved for this
    /// node) of ROS type `type_name` (`pkg/msg/Type`) with `qos`. It is a DDS writer of this
    /// node's participant, listed under the node in the ROS graph information
    /// ([`crate::entities_info`]).
    pub fn raw_publisher(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
        byte_order: CdrByteOrder,
    ) -> Result<RawPub, TransportError> {
        self.raw_writer(topic, type_name, qos, byte_order, None)
    }

    /// [`Self::raw_publisher`], with a reliable send window of `window` unacknowledged samples
    /// (rustdds's default without).
    fn raw_writer(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
        byte_order: CdrByteOrder,
        window: Option<i32>,
    ) -> Result<RawPub, TransportError> {
        let (resolved, dds_topic) = self.raw_topic(topic, type_name, qos)?;
        let mut policies = rustdds::QosPolicies::from(qos);
        if let Some(max_samples) = window {
            // rustdds bounds the unacknowledged samples of a reliable writer by
            // RESOURCE_LIMITS max_samples; not part of what discovery matches on.
            policies = policies.modify_by(
                &rustdds::QosPolicyBuilder::new()
                    .resource_limits(rustdds::policy::ResourceLimits {
                        max_samples,
                        max_instances: 1,
                        max_samples_per_instance: max_samples,
                    })
                    .build(),
            );
        }
        let raw_error = |e: rustdds::dds::CreateError| TransportError::Create {
            what: format!("a raw publisher on {resolved}"),
            reason: e.to_string(),
        };
        let publisher = self
            ._context
            .domain_participant()
            .create_publisher(&policies)
            .map_err(raw_error)?;
        let writer = match byte_order {
            CdrByteOrder::Little => RawWriter::Little(
                publisher
                    .create_datawriter_no_key::<RawSample, RawLittleEndian>(
                        &dds_topic,
                        Some(policies),
                    )
                    .map_err(raw_error)?,
            ),
            CdrByteOrder::Big => RawWriter::Big(
                publisher
                    .create_datawriter_no_key::<RawSample, RawBigEndian>(&dds_topic, Some(policies))
                    .map_err(raw_error)?,
            ),
        };
        self.list_under_node(Endpoint::Writer(ros2_client::Gid::from(match &writer {
            RawWriter::Little(w) => rustdds::RTPSEntity::guid(w),
            RawWriter::Big(w) => rustdds::RTPSEntity::guid(w),
        })))?;
        Ok(RawPub {
            writer,
            topic: resolved,
            order: byte_order,
            matched: std::cell::Cell::new(0),
            first: std::cell::Cell::new(true),
        })
    }

    /// A subscription to `topic` (resolved for this node) of ROS type `type_name` with `qos`
    /// that hands out the samples' bytes; listed under the node like [`Self::raw_publisher`].
    pub fn raw_subscription(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<RawSub, TransportError> {
        let (resolved, dds_topic) = self.raw_topic(topic, type_name, qos)?;
        let policies = rustdds::QosPolicies::from(qos);
        let raw_error = |e: rustdds::dds::CreateError| TransportError::Create {
            what: format!("a raw subscription to {resolved}"),
            reason: e.to_string(),
        };
        let reader = self
            ._context
            .domain_participant()
            .create_subscriber(&policies)
            .map_err(raw_error)?
            .create_simple_datareader_no_key::<RawSample, RawAdapter>(&dds_topic, Some(policies))
            .map_err(raw_error)?;
        self.list_under_node(Endpoint::Reader(ros2_client::Gid::from(
            rustdds::RTPSEntity::guid(&reader),
        )))?;
        Ok(RawSub {
            reader,
            topic: resolved,
        })
    }

    /// Lists a raw endpoint under this node in the ROS graph information
    /// ([`crate::entities_info`]).
    fn list_under_node(&mut self, endpoint: Endpoint) -> Result<(), TransportError> {
        if self.announcer.is_none() {
            let fqn = self.fully_qualified_name();
            let announcer =
                Announcer::new(&self._context, &fqn).map_err(|e| TransportError::Create {
                    what: format!("the graph information of {fqn}"),
                    reason: e.to_string(),
                })?;
            self.announcer = Some(announcer);
        }
        if let Some(a) = &self.announcer {
            a.add(endpoint);
        }
        Ok(())
    }

    /// After ros2-client announced the node's endpoints (it does whenever the node makes one),
    /// the raw endpoints are announced again.
    fn node_endpoints_changed(&self) {
        if let Some(a) = &self.announcer {
            a.refresh();
        }
    }

    /// The ROS topics' writers of other participants found by DDS discovery so far (DDS
    /// topics that are not ROS topics are left out).
    pub fn discovered_writers(&self) -> Vec<DiscoveredWriter> {
        use rustdds::RTPSEntity;
        let participant = self._context.domain_participant();
        let own = participant.guid_prefix();
        participant
            .discovered_writers()
            .into_iter()
            .filter(|w| w.writer_proxy.remote_writer_guid.prefix != own)
            .filter_map(|w| {
                let data = &w.publication_topic_data;
                Some(DiscoveredWriter {
                    guid: format!("{:?}", data.key),
                    topic: ros_topic_from_dds(&data.topic_name)?,
                    type_name: ros_type_from_dds(&data.type_name)?,
                    qos: QosProfile::from(&data.qos()),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids_follow_ros2() {
        assert_eq!(parse_domain_id("").unwrap(), 0);
        assert_eq!(parse_domain_id(" 42 ").unwrap(), 42);
        assert_eq!(parse_domain_id("232").unwrap(), 232);
        assert!(parse_domain_id("233").is_err());
        assert!(parse_domain_id("-1").is_err());
        assert!(parse_domain_id("seven").is_err());
    }

    #[test]
    fn per_episode_and_latched_profiles_are_what_the_issue_asks() {
        let e = per_episode_qos();
        assert!(matches!(e.reliability, Reliability::Reliable { .. }));
        assert_eq!(e.durability, Durability::Volatile);
        assert_eq!(
            e.history,
            History::KeepLast {
                depth: EPISODE_HISTORY
            }
        );
        let l = latched_qos();
        assert!(matches!(l.reliability, Reliability::Reliable { .. }));
        assert_eq!(l.durability, Durability::TransientLocal);
        assert_eq!(l.history, History::KeepLast { depth: 1 });
        for latched in [
            CONTEXT_DISTRIBUTION.delivery,
            POLICY.delivery,
            SUMMARY.delivery,
        ] {
            assert_eq!(latched, Delivery::Latched);
        }
        for per_episode in [EPISODE_REQUESTS.delivery, EPISODE_RESULTS.delivery] {
            assert_eq!(per_episode, Delivery::PerEpisode);
        }
    }
}
