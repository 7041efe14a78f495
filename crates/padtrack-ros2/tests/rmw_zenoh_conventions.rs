//! Key expressions, liveliness tokens, QoS strings and attachments against
//! the values rmw_zenoh_cpp itself produces, quoted from ros2/rmw_zenoh
//! docs/design.md ("Topic and Service name mapping to Zenoh key
//! expressions", "Graph Cache" and "Publishers"; the examples there are
//! demo_nodes_cpp's talker and listener on `chatter`).

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use padtrack_ros2::msg::{Message, PoseStamped, StringMessage};
use padtrack_ros2::rmw_zenoh::{
    ATTACHMENT_LEN, Attachment, Durability, EntityKind, NodeInfo, QosProfile, Reliability,
    TopicInfo, ZenohId, dds_type_name, endpoint_liveliness_token, entity_gid, mangle_name,
    node_liveliness_token,
};

const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

fn node(zid: &str, name: &str) -> NodeInfo {
    NodeInfo {
        domain_id: 2,
        zenoh_id: ZenohId::parse(zid).unwrap(),
        node_id: 0,
        enclave: "/".into(),
        namespace: "/".into(),
        name: name.into(),
    }
}

#[test]
fn data_key_expressions_are_rmw_zenohs() {
    // design.md: `chatter` with ROS_DOMAIN_ID=0, then under `/robot1`.
    let chatter = TopicInfo::for_message::<StringMessage>("/chatter", QosProfile::keep_last(10));
    assert_eq!(
        chatter.key_expr(0),
        format!("0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    );
    let namespaced =
        TopicInfo::for_message::<StringMessage>("/robot1/chatter", QosProfile::keep_last(10));
    assert_eq!(
        namespaced.key_expr(0),
        format!("0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    );
    // padtrack's own: the same rule on a geometry_msgs type.
    let pose =
        TopicInfo::for_message::<PoseStamped>("/padtrack/r1/pose", QosProfile::keep_last(10));
    assert_eq!(
        pose.key_expr(7),
        "7/padtrack/r1/pose/geometry_msgs::msg::dds_::PoseStamped_/\
         RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
    );
}

#[test]
fn dds_type_names_follow_rosidl_typesupport() {
    assert_eq!(
        dds_type_name("std_msgs/msg/String"),
        "std_msgs::msg::dds_::String_"
    );
    assert_eq!(
        dds_type_name(PoseStamped::type_name()),
        "geometry_msgs::msg::dds_::PoseStamped_"
    );
}

#[test]
fn node_liveliness_token_is_rmw_zenohs() {
    // design.md: the `listener` node.
    assert_eq!(
        node_liveliness_token(&node("aac3178e146ba6f1fc6e6a4085e77f21", "listener")),
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    );
}

#[test]
fn publisher_and_subscription_tokens_are_rmw_zenohs() {
    // design.md: talker's publisher (rclcpp QoS depth 7) and listener's
    // subscription (depth 10), both entity 10 of node 0.
    let talker = node("8b20917502ee955ac4476e0266340d5c", "talker");
    let publisher = TopicInfo::for_message::<StringMessage>("/chatter", QosProfile::keep_last(7));
    assert_eq!(
        endpoint_liveliness_token(&talker, 10, EntityKind::Publisher, &publisher),
        format!(
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/\
             std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
        )
    );
    let listener = node("aac3178e146ba6f1fc6e6a4085e77f21", "listener");
    let subscription =
        TopicInfo::for_message::<StringMessage>("/chatter", QosProfile::keep_last(10));
    assert_eq!(
        endpoint_liveliness_token(&listener, 10, EntityKind::Subscription, &subscription),
        format!(
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
             std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
        )
    );
}

#[test]
fn namespaces_and_topics_are_mangled_slash_by_slash() {
    assert_eq!(mangle_name("/padtrack/r1/pose"), "%padtrack%r1%pose");
    let mut tracker = node("1f", "tracker");
    tracker.namespace = "/lab/bed".into();
    let topic =
        TopicInfo::for_message::<PoseStamped>("/padtrack/r1/pose", QosProfile::keep_last(10));
    let token = endpoint_liveliness_token(&tracker, 3, EntityKind::Publisher, &topic);
    assert!(
        token.starts_with("@ros2_lv/2/1f/0/3/MP/%/%lab%bed/tracker/%padtrack%r1%pose/"),
        "{token}"
    );
    // One chunk per field: the mangled names hold no `/`.
    assert_eq!(token.split('/').count(), 13, "{token}");
}

#[test]
fn qos_writes_only_what_differs_from_rmw_zenohs_defaults() {
    // qos.cpp's defaults (reliable, volatile, keep last 42, infinite
    // durations, automatic liveliness) write as empty fields.
    assert_eq!(QosProfile::RMW_ZENOH_DEFAULT.to_key_expr(), "::,:,:,:,,");
    let latched_best_effort = QosProfile {
        reliability: Reliability::BestEffort,
        durability: Durability::TransientLocal,
        depth: 1,
        ..QosProfile::RMW_ZENOH_DEFAULT
    };
    // rmw's enum values: BEST_EFFORT = 2, TRANSIENT_LOCAL = 1.
    assert_eq!(latched_best_effort.to_key_expr(), "2:1:,1:,:,:,,");
}

#[test]
fn zenoh_ids_must_be_lowercase_hex() {
    assert!(ZenohId::parse("aac3178e146ba6f1fc6e6a4085e77f21").is_ok());
    for bad in ["", "AAC3", "aac3/", "g", &"a".repeat(33)] {
        let err = ZenohId::parse(bad).unwrap_err().to_string();
        assert!(err.contains("hexadecimal"), "{bad}: {err}");
    }
}

#[test]
fn attachment_layout_is_rmw_zenohs() {
    // design.md "Publishers": int64 LE sequence number, int64 LE source
    // timestamp (ns since the epoch), one byte GID length (16), 16 bytes
    // of GID.
    let gid: [u8; 16] = std::array::from_fn(|i| 0xa0 + i as u8);
    let attachment = Attachment {
        sequence_number: 0x0102_0304_0506_0708,
        source_timestamp_ns: 1_766_000_000_123_456_789,
        source_gid: gid,
    };
    let bytes = attachment.encode();
    assert_eq!(bytes.len(), ATTACHMENT_LEN);
    assert_eq!(ATTACHMENT_LEN, 33);
    assert_eq!(bytes[..8], [8, 7, 6, 5, 4, 3, 2, 1]);
    assert_eq!(bytes[8..16], 1_766_000_000_123_456_789i64.to_le_bytes());
    assert_eq!(bytes[16], 16);
    assert_eq!(bytes[17..], gid);
    assert_eq!(Attachment::decode(&bytes).unwrap(), attachment);
}

#[test]
fn malformed_attachments_are_refused_by_name() {
    let good = Attachment {
        sequence_number: 1,
        source_timestamp_ns: 2,
        source_gid: [3; 16],
    }
    .encode();
    let err = Attachment::decode(&good[..32]).unwrap_err().to_string();
    assert!(err.contains("32 bytes, expected 33"), "{err}");
    let mut wrong_len = good;
    wrong_len[16] = 15;
    let err = Attachment::decode(&wrong_len).unwrap_err().to_string();
    assert!(err.contains("GID length 15"), "{err}");
}

#[test]
fn gid_is_xxh3_128_of_the_token_low_half_first() {
    // XXH3-128 of the empty input (xxHash's own test vector):
    // high 0x99aa06d3014798d8, low 0x6001c324468d497f.
    let gid = entity_gid("");
    assert_eq!(gid[..8], 0x6001_c324_468d_497fu64.to_le_bytes());
    assert_eq!(gid[8..], 0x99aa_06d3_0147_98d8u64.to_le_bytes());
    // Distinct tokens, distinct GIDs.
    assert_ne!(
        entity_gid("@ros2_lv/0/1f/0/1/MP/%/%/a/%x/t/h/::,:,:,:,,"),
        entity_gid("@ros2_lv/0/1f/0/2/MP/%/%/a/%x/t/h/::,:,:,:,,")
    );
}
