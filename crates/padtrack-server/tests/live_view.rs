//! The Foxglove live view: a WebSocket client speaking `foxglove.sdk.v1`
//! sees the channels and receives pose messages while the pipeline runs.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use padtrack_geometry::PadGeometry;
use padtrack_server::foxglove_sink::FoxgloveSink;
use padtrack_server::pipeline::{FrameSink, Pipeline, PipelineConfig, Tracking};
use padtrack_server::sim_source::{SimPacing, SimSource};
use padtrack_sim::{Profile, RenderConfig, SimConfig};
use padtrack_types::{BedPose, RobotId};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// Wall-clock budget of the whole exchange.
const TEST_BUDGET: Duration = Duration::from_secs(20);

#[test]
fn a_websocket_client_subscribes_and_receives_poses() {
    let render = RenderConfig::profile(Profile::Realistic);
    let camera = render.camera;
    let config = SimConfig {
        render,
        frame_rate_hz: 50.0,
        ..SimConfig::default()
    };
    let source = SimSource::from_config(
        config,
        &[(RobotId(1), BedPose::new(1200.0, 900.0, 1.0))],
        "realistic",
        "127.0.0.1:0".parse().unwrap(),
        SimPacing::RealTime,
    )
    .unwrap();
    let sink = FoxgloveSink::start("127.0.0.1:0".parse().unwrap(), camera, 5.0).unwrap();
    let port = sink.port().unwrap();
    let tracking = Tracking::from_parts(
        Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).unwrap(),
        Tracker::new(TrackerConfig::default(), &[]).unwrap(),
    );
    let sinks: Vec<Box<dyn FrameSink>> = vec![Box::new(sink)];
    let pipeline =
        Pipeline::start(Box::new(source), tracking, sinks, PipelineConfig::default()).unwrap();

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let outcome = runtime.block_on(async {
        tokio::time::timeout(TEST_BUDGET, async {
            let mut request = format!("ws://127.0.0.1:{port}")
                .into_client_request()
                .unwrap();
            request
                .headers_mut()
                .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
            let (mut ws, response) = tokio_tungstenite::connect_async(request).await.unwrap();
            assert_eq!(
                response.headers().get("Sec-WebSocket-Protocol").unwrap(),
                "foxglove.sdk.v1"
            );
            let mut topics = std::collections::BTreeMap::new();
            let mut subscribed = false;
            let mut pose_messages = 0;
            while pose_messages < 3 {
                let Some(message) = ws.next().await else {
                    break;
                };
                match message.unwrap() {
                    Message::Text(text) => {
                        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                        if v["op"] == "advertise" {
                            for c in v["channels"].as_array().unwrap() {
                                topics.insert(
                                    c["topic"].as_str().unwrap().to_owned(),
                                    c["id"].as_u64().unwrap(),
                                );
                            }
                        }
                        if !subscribed {
                            if let Some(&id) = topics.get("/padtrack/poses") {
                                let subscribe = serde_json::json!({
                                    "op": "subscribe",
                                    "subscriptions": [{"id": 1, "channelId": id}],
                                });
                                ws.send(Message::Text(subscribe.to_string().into()))
                                    .await
                                    .unwrap();
                                subscribed = true;
                            }
                        }
                    }
                    Message::Binary(bytes) => {
                        // opcode 0x01, u32 subscription id, u64 log time, payload
                        assert_eq!(bytes[0], 0x01);
                        let sub = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
                        assert_eq!(sub, 1);
                        assert!(bytes.len() > 13, "a non-empty PosesInFrame");
                        pose_messages += 1;
                    }
                    _ => {}
                }
            }
            (topics, pose_messages)
        })
        .await
    });
    let report = pipeline.join();
    let (topics, pose_messages) = outcome.expect("the live view answered in time");
    for topic in [
        "/padtrack/poses",
        "/padtrack/annotations",
        "/camera/image/compressed",
        "/tf",
        "/padtrack/scene",
        "/padtrack/health",
    ] {
        assert!(topics.contains_key(topic), "{topic} advertised: {topics:?}");
    }
    assert_eq!(pose_messages, 3);
    assert!(report.health.frames_processed > 0);
}
