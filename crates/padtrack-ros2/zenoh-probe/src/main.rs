//! Publishes one geometry_msgs/PoseStamped the way rmw_zenoh_cpp does (key
//! expression, liveliness tokens, attachment) on a Zenoh peer session that
//! listens on 127.0.0.1 only, with multicast scouting off, and receives it
//! back on a second session connected to the first: a check that
//! padtrack-ros2's strings are valid Zenoh key expressions and that the
//! minimal feature set suffices for peer mode on loopback.

use std::time::Duration;

use padtrack_ros2::msg::{Header, Message, PoseStamped, Time};
use padtrack_ros2::rmw_zenoh::{
    Attachment, EntityKind, NodeInfo, QosProfile, TopicInfo, ZenohId, endpoint_liveliness_token,
    entity_gid, node_liveliness_token,
};
use zenoh::Wait;

/// How long the receiving side waits for the sample.
const RECEIVE_TIMEOUT: Duration = Duration::from_secs(5);

fn config(listen: &str, connect: &[String]) -> zenoh::Config {
    let mut config = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"peer\"".to_owned()),
        ("listen/endpoints", format!("[\"{listen}\"]")),
        ("connect/endpoints", format!("{connect:?}")),
        ("scouting/multicast/enabled", "false".to_owned()),
    ] {
        if let Err(e) = config.insert_json5(key, &value) {
            panic!("config {key} = {value}: {e}");
        }
    }
    config
}

fn main() -> zenoh::Result<()> {
    // A free loopback port for the publisher to listen on (the session
    // API does not report the port it picked for `:0` without `unstable`).
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let publisher_session = zenoh::open(config(&listen, &[])).wait()?;
    let locators = vec![listen];
    let subscriber_session = zenoh::open(config("tcp/127.0.0.1:0", &locators)).wait()?;

    let zid = publisher_session.zid().to_string();
    println!("publisher session {zid} listening on {locators:?}");
    let node = NodeInfo {
        domain_id: 0,
        zenoh_id: ZenohId::parse(&zid)?,
        node_id: 0,
        enclave: "/".into(),
        namespace: "/".into(),
        name: "padtrack".into(),
    };
    let topic =
        TopicInfo::for_message::<PoseStamped>("/padtrack/r1/pose", QosProfile::keep_last(10));
    let node_token = node_liveliness_token(&node);
    let publisher_token = endpoint_liveliness_token(&node, 1, EntityKind::Publisher, &topic);
    let key = topic.key_expr(node.domain_id);
    println!(
        "node token      {node_token}\npublisher token {publisher_token}\nkey             {key}"
    );

    let tokens_seen = subscriber_session
        .liveliness()
        .declare_subscriber("@ros2_lv/0/**")
        .wait()?;
    let subscriber = subscriber_session.declare_subscriber(&key).wait()?;
    let _node_token = publisher_session
        .liveliness()
        .declare_token(&node_token)
        .wait()?;
    let _publisher_token = publisher_session
        .liveliness()
        .declare_token(&publisher_token)
        .wait()?;
    let publisher = publisher_session.declare_publisher(&key).wait()?;

    let message = PoseStamped {
        header: Header {
            stamp: Time::from_unix_nanos(1_766_000_000_000_000_000)?,
            frame_id: "bed".into(),
        },
        ..PoseStamped::default()
    };
    let attachment = Attachment {
        sequence_number: 1,
        source_timestamp_ns: 1_766_000_000_000_000_001,
        source_gid: entity_gid(&publisher_token),
    };
    // Routes take a moment to propagate between the two sessions: publish
    // until the sample arrives, a bounded number of times.
    for attempt in 1..=50 {
        publisher
            .put(message.encode())
            .attachment(attachment.encode().to_vec())
            .wait()?;
        if let Ok(Some(sample)) = subscriber.recv_timeout(RECEIVE_TIMEOUT / 50) {
            let decoded = PoseStamped::decode(&sample.payload().to_bytes())?;
            let got = sample
                .attachment()
                .map(|a| Attachment::decode(&a.to_bytes()))
                .transpose()?;
            assert_eq!(decoded, message);
            assert_eq!(got, Some(attachment));
            println!("received on attempt {attempt}: {decoded:?}");
            let mut tokens = Vec::new();
            while let Ok(Some(token)) = tokens_seen.try_recv() {
                tokens.push(token.key_expr().to_string());
            }
            println!("liveliness tokens seen: {tokens:#?}");
            return Ok(());
        }
    }
    Err("no sample within the timeout".into())
}
