//! The live view's WebSocket server: browsers are refused unless their
//! page is on this machine or an allowed origin (issue 14: any web page in
//! the operator's browser could read the camera and the poses), native
//! clients are served, and what it sends parses with the foxglove crate's
//! own protocol parser.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::time::Duration;

use foxglove::ws_protocol::server::ServerMessage;
use foxglove::{Context, Schema};
use futures_util::{SinkExt, StreamExt};
use padtrack_server::live_server::{LiveServer, LiveServerConfig, OriginPolicy};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// Wall-clock budget of each exchange.
const BUDGET: Duration = Duration::from_secs(10);

fn server(allowed: &[&str], backlog: usize) -> (Arc<Context>, LiveServer) {
    let context = Context::new();
    let origins =
        OriginPolicy::new(&allowed.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>()).unwrap();
    let server = LiveServer::start(
        "127.0.0.1:0".parse().unwrap(),
        &context,
        LiveServerConfig { origins, backlog },
    )
    .unwrap();
    (context, server)
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// Connects with an optional Origin header; `Err(status)` when refused.
async fn connect(port: u16, origin: Option<&str>) -> Result<Ws, u16> {
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    if let Some(origin) = origin {
        request
            .headers_mut()
            .insert("Origin", origin.parse().unwrap());
    }
    match tokio_tungstenite::connect_async(request).await {
        Ok((ws, _)) => Ok(ws),
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => {
            Err(response.status().as_u16())
        }
        Err(e) => panic!("unexpected handshake error: {e}"),
    }
}

async fn next_text(ws: &mut Ws) -> String {
    loop {
        match ws.next().await.unwrap().unwrap() {
            Message::Text(t) => return t.to_string(),
            Message::Binary(_) => {}
            other => panic!("unexpected {other:?}"),
        }
    }
}

#[test]
fn browsers_on_other_origins_are_refused_and_counted() {
    let (_context, server) = server(&[], 16);
    let port = server.port();
    runtime().block_on(async {
        tokio::time::timeout(BUDGET, async {
            for origin in [
                "https://evil.example",
                "https://app.foxglove.dev",
                "http://localhost.evil.example:8765",
                "null",
            ] {
                assert_eq!(
                    connect(port, Some(origin)).await.err(),
                    Some(403),
                    "{origin}"
                );
            }
            for allowed in [
                None,
                Some("http://localhost:3000"),
                Some("http://127.0.0.1"),
                Some("http://[::1]:9"),
            ] {
                let mut ws = connect(port, allowed).await.expect("allowed");
                let info = next_text(&mut ws).await;
                assert!(
                    matches!(
                        ServerMessage::parse_json(&info),
                        Ok(ServerMessage::ServerInfo(_))
                    ),
                    "{info}"
                );
            }
        })
        .await
        .expect("in time");
    });
    let stats = server.stats();
    assert_eq!(stats.refused_origins, 4);
    assert_eq!(stats.accepted, 4);
}

#[test]
fn an_allowed_origin_is_served_and_others_still_refused() {
    let (_context, server) = server(&["https://app.foxglove.dev"], 16);
    let port = server.port();
    runtime().block_on(async {
        tokio::time::timeout(BUDGET, async {
            assert!(
                connect(port, Some("https://app.foxglove.dev"))
                    .await
                    .is_ok()
            );
            assert_eq!(
                connect(port, Some("https://evil.example")).await.err(),
                Some(403)
            );
        })
        .await
        .expect("in time");
    });
    assert_eq!(server.stats().refused_origins, 1);
}

#[test]
fn clients_subscribe_receive_and_see_channels_come_and_go() {
    let (context, server) = server(&[], 16);
    let port = server.port();
    let schema = Schema::new("t", "jsonschema", br#"{"type":"object"}"#.to_vec());
    let channel = context
        .channel_builder("/t")
        .message_encoding("json")
        .schema(schema.clone())
        .build_raw()
        .unwrap();
    runtime().block_on(async {
        tokio::time::timeout(BUDGET, async {
            let mut ws = connect(port, None).await.unwrap();
            next_text(&mut ws).await; // serverInfo
            let advertised = next_text(&mut ws).await;
            let Ok(ServerMessage::Advertise(ad)) = ServerMessage::parse_json(&advertised) else {
                panic!("{advertised}");
            };
            assert_eq!(ad.channels.len(), 1);
            assert_eq!(ad.channels[0].topic, "/t");
            let id = ad.channels[0].id;
            assert!(!channel.has_sinks(), "no subscriber yet: nothing encoded");
            let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": id}]});
            ws.send(Message::Text(subscribe.to_string().into())).await.unwrap();
            // The subscription reaches the context, then messages flow.
            let mut waited = 0;
            while !channel.has_sinks() && waited < 200 {
                tokio::time::sleep(Duration::from_millis(5)).await;
                waited += 1;
            }
            assert!(channel.has_sinks());
            channel.log_with_meta(br#"{"x":1}"#, foxglove::PartialMetadata { log_time: Some(42) });
            let Message::Binary(bytes) = ws.next().await.unwrap().unwrap() else {
                panic!("a binary message");
            };
            let Ok(ServerMessage::MessageData(m)) = ServerMessage::parse_binary(&bytes) else {
                panic!("{bytes:?}");
            };
            assert_eq!((m.subscription_id, m.log_time), (7, 42));
            assert_eq!(&*m.data, br#"{"x":1}"#);
            // A channel added later is advertised, a closed one unadvertised.
            let _later = context.channel_builder("/later").message_encoding("json").schema(schema).build_raw().unwrap();
            let text = next_text(&mut ws).await;
            assert!(matches!(ServerMessage::parse_json(&text), Ok(ServerMessage::Advertise(_))), "{text}");
            channel.close();
            let text = next_text(&mut ws).await;
            let Ok(ServerMessage::Unadvertise(u)) = ServerMessage::parse_json(&text) else {
                panic!("{text}");
            };
            assert_eq!(u.channel_ids, vec![id]);
        })
        .await
        .expect("in time");
    });
}

/// A client that never reads costs only its own oldest messages.
#[test]
fn a_client_that_never_reads_loses_its_oldest_messages_and_blocks_nothing() {
    let backlog = 8;
    let (context, server) = server(&[], backlog);
    let port = server.port();
    let channel = context
        .channel_builder("/big")
        .message_encoding("json")
        .schema(Schema::new("b", "jsonschema", b"{}".to_vec()))
        .build_raw()
        .unwrap();
    let rt = runtime();
    let mut ws = rt.block_on(async {
        let mut ws = connect(port, None).await.unwrap();
        next_text(&mut ws).await;
        let ad = next_text(&mut ws).await;
        let Ok(ServerMessage::Advertise(ad)) = ServerMessage::parse_json(&ad) else {
            panic!("{ad}");
        };
        let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": ad.channels[0].id}]});
        ws.send(Message::Text(subscribe.to_string().into())).await.unwrap();
        ws
    });
    for _ in 0..400 {
        if channel.has_sinks() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // 128 MB in 64 KiB messages, far more than the socket buffers hold:
    // if logging waited for the client, this loop would never end.
    let payload = vec![b' '; 64 * 1024];
    let sent = 2000;
    for _ in 0..sent {
        channel.log(&payload);
    }
    // All but the queue and what the kernel buffered were dropped.
    let dropped = server.stats().dropped;
    assert!(dropped > sent / 2 && dropped <= sent, "{dropped} of {sent}");
    rt.block_on(async {
        let _ = ws.close(None).await;
    });
}
