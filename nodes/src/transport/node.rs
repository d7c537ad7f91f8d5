//! One process's connection to the graph: its DDS context and ROS 2 node, the node's name,
//! namespace, remaps, domain and declared parameters ([`NodeSpec`]), and the typed publishers
//! and subscriptions it makes.

use std::marker::PhantomData;
use std::sync::Arc;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds;
use ros2_client::qos::History;
use ros2_client::{Context, Name, Node, NodeName, NodeOptions, ParameterValue, QosProfile};
use sprl_msgs::SprlMessage;

use super::discovered::{
    DiscoveredWriter, message_type_name, ros_topic_from_dds, ros_type_from_dds,
};
use super::error::TransportError;
use super::error::create_error;
use super::raw::{RawPub, RawSub, RawWriter};
use super::sample::{CdrByteOrder, RawAdapter, RawBigEndian, RawLittleEndian, RawSample};
use super::topics::TopicSpec;
use super::typed::{Pub, Sub};
use crate::args::Remap;
use crate::entities_info::{Announcer, Endpoint};
use crate::names::{self, NameError};
use crate::rosout::{self, RosoutSink};

/// The unacknowledged samples a graph writer may hold before a write waits for
/// acknowledgments (RESOURCE_LIMITS max_samples; rustdds's default is 8192). A reliable
/// reader slower than the graph (an rclpy tool, about 2000 samples a second) falls behind by
/// up to a whole run's per-episode samples (35,900 for gate-precision); the writer keeps them
/// for it, so that it neither loses them nor slows the run. Acknowledged samples are dropped,
/// so with readers that keep up the writer holds few.
pub(super) const SEND_WINDOW: i32 = 1 << 17;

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

/// Which peers a participant reaches, from `ROS_AUTOMATIC_DISCOVERY_RANGE` as ROS 2 reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Every interface (unset, empty, `SUBNET` or `SYSTEM_DEFAULT`): rustdds's default.
    Subnet,
    /// `LOCALHOST`: the participant announces and joins multicast on the loopback interface
    /// only, so it reaches the participants of this host only. Its peers then send to it over
    /// loopback, whose MTU (64 KiB) holds a gate request batch (13 KB) in one datagram where an
    /// Ethernet address (1,500) takes ten fragments.
    Localhost,
}

/// The discovery range from `ROS_AUTOMATIC_DISCOVERY_RANGE`.
pub fn discovery_range_from_env() -> Result<DiscoveryRange, TransportError> {
    match std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE") {
        Err(_) => Ok(DiscoveryRange::Subnet),
        Ok(text) => parse_discovery_range(&text),
    }
}

/// Parses a `ROS_AUTOMATIC_DISCOVERY_RANGE` value; `OFF` (no discovery at all) is refused, as
/// the graph's nodes find each other by discovery.
pub fn parse_discovery_range(text: &str) -> Result<DiscoveryRange, TransportError> {
    match text.trim() {
        "" | "SUBNET" | "SYSTEM_DEFAULT" => Ok(DiscoveryRange::Subnet),
        "LOCALHOST" => Ok(DiscoveryRange::Localhost),
        _ => Err(TransportError::DiscoveryRange(text.to_string())),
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
    pub(super) announcer: Option<Announcer>,
    // The node's /rosout writer, attached to the creating thread; dropped before the node.
    pub(super) rosout: Option<(rosout::AttachGuard, Arc<RosoutSink>)>,
    // `None` only while dropping.
    pub(super) node: Option<Node>,
    pub(super) spinner: Option<std::thread::JoinHandle<()>>,
    pub(super) spec: NodeSpec,
    // Kept for the lifetime of the node; dropping its last reference shuts DDS down.
    pub(super) _context: Context,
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

impl Transport {
    /// Joins the domain and creates the node, declaring `spec.parameters` and starting the
    /// standard parameter services.
    pub fn new(spec: NodeSpec) -> Result<Transport, TransportError> {
        names::check_node_name(&spec.name)?;
        names::check_namespace(&spec.namespace)?;
        let joined = Instant::now();
        let mut builder = rustdds::DomainParticipantBuilder::new(spec.domain_id);
        if discovery_range_from_env()? == DiscoveryRange::Localhost {
            builder = builder.with_only_networks([std::net::Ipv4Addr::LOCALHOST]);
        }
        let participant = builder.build().map_err(|e| TransportError::Create {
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

    pub(super) fn node(&self) -> &Node {
        self.node
            .as_ref()
            .expect("the node is only taken while dropping")
    }

    pub(super) fn node_mut(&mut self) -> &mut Node {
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

    /// A publisher on `spec`'s topic with `spec`'s QoS: a DDS writer of this node's participant
    /// that sends the message's CDR little-endian bytes ([`sprl_msgs::encode`]), listed under
    /// the node like [`Self::raw_publisher`], with a send window of `SEND_WINDOW`. It is a rustdds writer rather than a ros2-client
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

    /// The publisher of the markers ([`super::MARKERS`], `visualization_msgs/msg/MarkerArray`):
    /// a writer of pre-encoded samples like [`Self::publisher`]'s, with its send window.
    pub fn markers_publisher(&mut self) -> Result<RawPub, TransportError> {
        let spec = &super::MARKERS;
        self.raw_writer(
            spec.name,
            sprl_msgs::foreign::definitions::MARKER_ARRAY,
            &spec.delivery.qos(),
            CdrByteOrder::Little,
            Some(SEND_WINDOW),
        )
    }

    /// A subscription to `spec`'s topic with `spec`'s QoS: a DDS reader of this node's
    /// participant, listed under the node like [`Self::raw_subscription`], whose samples are
    /// decoded by [`sprl_msgs::decode`] ([`Sub`]).
    pub fn subscription<T: SprlMessage>(
        &mut self,
        spec: &TopicSpec<T>,
    ) -> Result<Sub<T>, TransportError> {
        let inner =
            self.raw_subscription(spec.name, &T::ros_type_name(), &spec.delivery.reader_qos())?;
        Ok(Sub {
            inner,
            held: Default::default(),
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

    /// [`RawPub::matched`] of a publisher.
    pub fn matched<T: SprlMessage>(&self, publisher: &Pub<T>) -> (usize, bool) {
        publisher.raw.matched()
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

impl Transport {
    /// Lists a raw endpoint under this node in the ROS graph information
    /// ([`crate::entities_info`]).
    pub(super) fn list_under_node(&mut self, endpoint: Endpoint) -> Result<(), TransportError> {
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
    pub(super) fn node_endpoints_changed(&self) {
        if let Some(a) = &self.announcer {
            a.refresh();
        }
    }
}

/// The raw endpoints and what discovery found.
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
    pub(super) fn raw_writer(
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
        Ok(RawPub::new(writer, resolved, byte_order))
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
        Ok(RawSub::new(reader, resolved))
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
    fn discovery_ranges_follow_ros2_and_refuse_off() {
        assert_eq!(parse_discovery_range("").unwrap(), DiscoveryRange::Subnet);
        assert_eq!(
            parse_discovery_range("SYSTEM_DEFAULT").unwrap(),
            DiscoveryRange::Subnet
        );
        assert_eq!(
            parse_discovery_range(" LOCALHOST").unwrap(),
            DiscoveryRange::Localhost
        );
        for bad in ["OFF", "localhost", "LAN"] {
            let e = parse_discovery_range(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("LOCALHOST"), "{e}");
        }
    }

    #[test]
    fn domain_ids_follow_ros2() {
        assert_eq!(parse_domain_id("").unwrap(), 0);
        assert_eq!(parse_domain_id(" 42 ").unwrap(), 42);
        assert_eq!(parse_domain_id("232").unwrap(), 232);
        assert!(parse_domain_id("233").is_err());
        assert!(parse_domain_id("-1").is_err());
        assert!(parse_domain_id("seven").is_err());
    }
}
