//! What the DDS layer could not do.

use super::sample::CdrByteOrder;
use crate::names::NameError;

/// Something the DDS layer could not do.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// `ROS_DOMAIN_ID` is not a domain id.
    #[error("ROS_DOMAIN_ID={0:?} is not an integer from 0 to 232")]
    DomainId(String),
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE` is not a range these nodes support.
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE={0:?} is not supported: use SUBNET (the default), \
         SYSTEM_DEFAULT (the same) or LOCALHOST"
    )]
    DiscoveryRange(String),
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
    /// The poll that wakes a node's loop on new samples could not be made or set up.
    #[error("waiting for samples: {0}")]
    Wakeup(String),
}

pub(super) fn create_error(
    what: impl Into<String>,
) -> impl FnOnce(ros2_client::CreateError) -> TransportError {
    let what = what.into();
    move |e| TransportError::Create {
        what,
        reason: e.to_string(),
    }
}
