//! rmw_zenoh_cpp's conventions, so that ROS 2 nodes on
//! `RMW_IMPLEMENTATION=rmw_zenoh_cpp` see padtrack's publishers as their
//! own (ros2/rmw_zenoh docs/design.md and rmw_zenoh_cpp/src/detail/
//! liveliness_utils.cpp, attachment_helpers.cpp, qos.cpp):
//!
//! - data key expression: `<domain_id>/<topic>/<dds_type>/<type_hash>`,
//!   the topic's fully qualified name with its leading and trailing `/`
//!   removed, the type as DDS spells it (`geometry_msgs::msg::dds_::
//!   PoseStamped_`) and its RIHS01 hash;
//! - liveliness tokens, one per node and one per publisher, under the
//!   hermetic prefix `@ros2_lv`:
//!   `@ros2_lv/<domain>/<zid>/<node_id>/<node_id>/NN/<enclave>/<ns>/<node>`
//!   and `@ros2_lv/<domain>/<zid>/<node_id>/<entity_id>/MP/<enclave>/<ns>/
//!   <node>/<topic>/<dds_type>/<type_hash>/<qos>`, where each name is
//!   mangled (every `/` becomes `%`, so the root namespace `/` is `%`) and
//!   the QoS is [`QosProfile::to_key_expr`];
//! - every sample carries a 33-byte attachment: sequence number (int64 LE),
//!   source timestamp (int64 LE, ns since the Unix epoch), the GID length
//!   (one byte, 16) and the publisher's 16-byte GID, which is the XXH3-128
//!   hash of its liveliness key expression (low 64 bits first, each little
//!   endian).

use xxhash_rust::xxh3::xxh3_128;

use crate::error::{Error, Result};
use crate::msg::Message;
use crate::type_hash::TypeHash;

/// Prefix of every liveliness token: a Zenoh hermetic namespace (`*` and
/// `**` never match it).
pub const LIVELINESS_ADMIN_SPACE: &str = "@ros2_lv";

/// What replaces `/` inside one chunk of a liveliness token.
pub const SLASH_REPLACEMENT: char = '%';

/// Bytes of a publisher GID (`RMW_GID_STORAGE_SIZE`).
pub const GID_LEN: usize = 16;

/// Bytes of a sample attachment: sequence number, timestamp, GID length,
/// GID.
pub const ATTACHMENT_LEN: usize = 8 + 8 + 1 + GID_LEN;

/// Longest Zenoh session id, hexadecimal digits (128 bits).
const MAX_ZENOH_ID_HEX_DIGITS: usize = 32;

/// The DDS spelling of a ROS type name: `pkg/msg/Name` becomes
/// `pkg::msg::dds_::Name_`.
pub fn dds_type_name(ros_type_name: &str) -> String {
    match ros_type_name.rsplit_once('/') {
        Some((package_and_kind, name)) => {
            format!("{}::dds_::{name}_", package_and_kind.replace('/', "::"))
        }
        None => format!("{ros_type_name}_"),
    }
}

/// `/` → `%`, as rmw_zenoh's `mangle_name`.
pub fn mangle_name(name: &str) -> String {
    name.replace('/', "%")
}

/// The data key expression of `topic` (a fully qualified name) carrying
/// `dds_type` with hash `type_hash` in ROS domain `domain_id`.
pub fn topic_key_expr(domain_id: u32, topic: &str, dds_type: &str, type_hash: &TypeHash) -> String {
    let name = topic.strip_prefix('/').unwrap_or(topic);
    let name = name.strip_suffix('/').unwrap_or(name);
    format!("{domain_id}/{name}/{dds_type}/{type_hash}")
}

/// A Zenoh session id as rmw_zenoh writes it into tokens: lowercase hex.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohId(String);

impl ZenohId {
    /// Checks `hex` (what the zenoh crate's `ZenohId` displays as).
    pub fn parse(hex: &str) -> Result<Self> {
        let valid = (1..=MAX_ZENOH_ID_HEX_DIGITS).contains(&hex.len())
            && hex
                .bytes()
                .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
        if valid {
            Ok(Self(hex.to_owned()))
        } else {
            Err(Error::InvalidZenohId(hex.chars().take(64).collect()))
        }
    }

    /// The hex digits.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// A ROS node as its liveliness token describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The session the node lives in.
    pub zenoh_id: ZenohId,
    /// The node's id within its context (rmw_zenoh counts from 0).
    pub node_id: u64,
    /// SROS enclave, `/` when unset.
    pub enclave: String,
    /// Namespace, `/` for the root.
    pub namespace: String,
    /// The node's name.
    pub name: String,
}

/// Kind of entity a liveliness token announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// `NN`.
    Node,
    /// `MP`, a message publisher.
    Publisher,
    /// `MS`, a message subscription.
    Subscription,
    /// `SS`, a service server.
    ServiceServer,
    /// `SC`, a service client.
    ServiceClient,
}

impl EntityKind {
    /// The two letters in the token.
    pub const fn as_str(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
            EntityKind::ServiceServer => "SS",
            EntityKind::ServiceClient => "SC",
        }
    }
}

/// A topic as a publisher's or subscription's token describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Fully qualified topic name (`/padtrack/r1/pose`).
    pub name: String,
    /// DDS type name.
    pub dds_type: String,
    /// RIHS01 hash of the type.
    pub type_hash: TypeHash,
    /// The endpoint's QoS.
    pub qos: QosProfile,
}

impl TopicInfo {
    /// `topic` carrying messages of type `M`.
    pub fn for_message<M: Message>(topic: &str, qos: QosProfile) -> Self {
        Self {
            name: topic.to_owned(),
            dds_type: dds_type_name(M::type_name()),
            type_hash: M::type_hash(),
            qos,
        }
    }

    /// The data key expression in `domain_id`.
    pub fn key_expr(&self, domain_id: u32) -> String {
        topic_key_expr(domain_id, &self.name, &self.dds_type, &self.type_hash)
    }
}

fn node_prefix(node: &NodeInfo, entity_id: u64, kind: EntityKind) -> String {
    format!(
        "{LIVELINESS_ADMIN_SPACE}/{}/{}/{}/{entity_id}/{}/{}/{}/{}",
        node.domain_id,
        node.zenoh_id.as_str(),
        node.node_id,
        kind.as_str(),
        mangle_name(&node.enclave),
        mangle_name(&node.namespace),
        mangle_name(&node.name),
    )
}

/// The liveliness token of a node (its entity id is its node id).
pub fn node_liveliness_token(node: &NodeInfo) -> String {
    node_prefix(node, node.node_id, EntityKind::Node)
}

/// The liveliness token of a publisher, subscription, service or client
/// `entity_id` of `node` on `topic`.
pub fn endpoint_liveliness_token(
    node: &NodeInfo,
    entity_id: u64,
    kind: EntityKind,
    topic: &TopicInfo,
) -> String {
    format!(
        "{}/{}/{}/{}/{}",
        node_prefix(node, entity_id, kind),
        mangle_name(&topic.name),
        mangle_name(&topic.dds_type),
        mangle_name(&topic.type_hash.to_string()),
        topic.qos.to_key_expr(),
    )
}

/// The GID rmw_zenoh gives the entity of `liveliness_token`: XXH3-128 of
/// the token, low half then high half, each little endian.
pub fn entity_gid(liveliness_token: &str) -> [u8; GID_LEN] {
    let hash = xxh3_128(liveliness_token.as_bytes());
    let mut gid = [0; GID_LEN];
    gid[..8].copy_from_slice(&(hash as u64).to_le_bytes());
    gid[8..].copy_from_slice(&((hash >> 64) as u64).to_le_bytes());
    gid
}

/// What rmw_zenoh attaches to every sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's count of samples, from 1.
    pub sequence_number: i64,
    /// When the sample was published, ns since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID ([`entity_gid`]).
    pub source_gid: [u8; GID_LEN],
}

impl Attachment {
    /// The 33 bytes (zenoh-cpp's `ext::Serializer` layout: two int64 LE,
    /// then the GID array as a LEB128 length, 16, and its bytes).
    pub fn encode(&self) -> [u8; ATTACHMENT_LEN] {
        let mut bytes = [0; ATTACHMENT_LEN];
        bytes[..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        bytes[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        bytes[16] = GID_LEN as u8;
        bytes[17..].copy_from_slice(&self.source_gid);
        bytes
    }

    /// Reads an attachment; any other length or GID length is an error.
    pub fn decode(bytes: &[u8]) -> Result<Self> {
        let Ok(bytes) = <&[u8; ATTACHMENT_LEN]>::try_from(bytes) else {
            return Err(Error::Attachment(format!(
                "{} bytes, expected {ATTACHMENT_LEN}",
                bytes.len()
            )));
        };
        if usize::from(bytes[16]) != GID_LEN {
            return Err(Error::Attachment(format!(
                "GID length {} at byte 16, expected {GID_LEN}",
                bytes[16]
            )));
        }
        let int64 = |at: usize| {
            let mut b = [0; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(b)
        };
        let mut source_gid = [0; GID_LEN];
        source_gid.copy_from_slice(&bytes[17..]);
        Ok(Self {
            sequence_number: int64(0),
            source_timestamp_ns: int64(8),
            source_gid,
        })
    }
}

/// A duration in an rmw QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RmwDuration {
    /// Seconds.
    pub sec: u64,
    /// Nanoseconds.
    pub nsec: u64,
}

impl RmwDuration {
    /// `RMW_DURATION_INFINITE`: i64::MAX nanoseconds as (s, ns).
    pub const INFINITE: Self = Self {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
}

/// Reliability (numbers of rmw's `rmw_qos_reliability_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Retransmit until delivered.
    Reliable = 1,
    /// May drop.
    BestEffort = 2,
}

/// Durability (numbers of `rmw_qos_durability_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Late joiners get the last `depth` samples.
    TransientLocal = 1,
    /// Only subscribers present at publication get a sample.
    Volatile = 2,
}

/// History (numbers of `rmw_qos_history_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum History {
    /// Keep the last `depth` samples.
    KeepLast = 1,
    /// Keep everything.
    KeepAll = 2,
}

/// Liveliness (numbers of `rmw_qos_liveliness_policy_e`); rmw_zenoh
/// supports only automatic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveliness {
    /// Managed by the middleware.
    Automatic = 1,
}

/// An endpoint's QoS, the parts rmw_zenoh writes into its token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QosProfile {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// History.
    pub history: History,
    /// History depth.
    pub depth: u32,
    /// Deadline.
    pub deadline: RmwDuration,
    /// Lifespan.
    pub lifespan: RmwDuration,
    /// Liveliness.
    pub liveliness: Liveliness,
    /// Liveliness lease.
    pub liveliness_lease_duration: RmwDuration,
}

/// rmw_zenoh's default history depth (`RMW_ZENOH_DEFAULT_HISTORY_DEPTH`).
pub const RMW_ZENOH_DEFAULT_DEPTH: u32 = 42;

impl QosProfile {
    /// rmw_zenoh's defaults (qos.cpp): reliable, volatile, keep last 42,
    /// infinite deadline, lifespan and lease, automatic liveliness. The
    /// token writes only what differs from these.
    pub const RMW_ZENOH_DEFAULT: Self = Self {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        history: History::KeepLast,
        depth: RMW_ZENOH_DEFAULT_DEPTH,
        deadline: RmwDuration::INFINITE,
        lifespan: RmwDuration::INFINITE,
        liveliness: Liveliness::Automatic,
        liveliness_lease_duration: RmwDuration::INFINITE,
    };

    /// Reliable, volatile, keep last `depth` (rclcpp's `QoS(depth)`).
    pub const fn keep_last(depth: u32) -> Self {
        Self {
            depth,
            ..Self::RMW_ZENOH_DEFAULT
        }
    }

    /// The compact form in the token, rmw_zenoh's `qos_to_keyexpr`:
    /// `rel:dur:hist,depth:dl_s,dl_ns:ls_s,ls_ns:live,lease_s,lease_ns`,
    /// each value empty where it equals [`Self::RMW_ZENOH_DEFAULT`].
    pub fn to_key_expr(&self) -> String {
        let d = &Self::RMW_ZENOH_DEFAULT;
        fn part<T: PartialEq>(value: T, default: T, text: impl Fn(T) -> String) -> String {
            if value == default {
                String::new()
            } else {
                text(value)
            }
        }
        let n = |v: u64| v.to_string();
        format!(
            "{}:{}:{},{}:{},{}:{},{}:{},{},{}",
            part(self.reliability, d.reliability, |v| (v as u8).to_string()),
            part(self.durability, d.durability, |v| (v as u8).to_string()),
            part(self.history, d.history, |v| (v as u8).to_string()),
            part(self.depth, d.depth, |v| v.to_string()),
            part(self.deadline.sec, d.deadline.sec, n),
            part(self.deadline.nsec, d.deadline.nsec, n),
            part(self.lifespan.sec, d.lifespan.sec, n),
            part(self.lifespan.nsec, d.lifespan.nsec, n),
            part(self.liveliness, d.liveliness, |v| (v as u8).to_string()),
            part(
                self.liveliness_lease_duration.sec,
                d.liveliness_lease_duration.sec,
                n
            ),
            part(
                self.liveliness_lease_duration.nsec,
                d.liveliness_lease_duration.nsec,
                n
            ),
        )
    }
}
