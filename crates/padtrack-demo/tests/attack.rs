//! Issue 14's attacks on the demo's two links, against the simulator:
//! forged, bit-flipped, replayed and seq-jumped command frames, forged,
//! replayed and made-up pose datagrams. With the authenticated links they
//! change nothing (the same trajectory to the last bit) and are counted;
//! the watchdog still stops robots whose controller died; on an insecure
//! link the same frames blind the robots, as they did before.

// Test code: a failed precondition should abort the test loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use padtrack_demo::DemoConfig;
use padtrack_demo::adversary::AttackConfig;
use padtrack_demo::summary::Summary;

/// Attacks sent after the simulator read its last datagram (it stops
/// reading at the end of the run, the attacker a little later): at most
/// one per 5 ms over the ~0.2 s the run takes to wind down.
const UNREAD_TAIL: u64 = 40;

/// `counted` is what the robots saw of `sent`: all of it but the tail.
fn all_but_the_tail(counted: u64, sent: u64, what: &str) {
    assert!(
        counted <= sent && sent - counted <= UNREAD_TAIL,
        "{what}: {counted} counted of {sent} sent"
    );
}

fn run(config: &DemoConfig) -> (padtrack_demo::DemoOutcome, Summary) {
    let outcome = padtrack_demo::run(config).expect("demo runs");
    let summary = Summary::from_outcome(&outcome);
    (outcome, summary)
}

#[test]
fn an_attacker_on_both_links_changes_nothing_and_is_counted() {
    let plain = DemoConfig::new("square", "default", 3);
    let attacked = DemoConfig {
        attack: Some(AttackConfig::new(11)),
        ..plain.clone()
    };
    let (_, reference) = run(&plain);
    let (outcome, summary) = run(&attacked);
    let attack = outcome.attack.expect("the attacker ran");
    assert!(summary.formed, "{summary:#?}");
    assert_eq!(summary.trajectory_digest, reference.trajectory_digest);
    assert_eq!(summary.commands_accepted, reference.commands_accepted);

    // Every forgery reached the robots and was refused for what it is.
    assert!(attack.random_tags > 0 && attack.bit_flips > 0 && attack.seq_jumps > 0);
    assert!(attack.unauthenticated > 0 && attack.replays > 0);
    all_but_the_tail(summary.commands_forged, attack.forged_frames(), "forged");
    all_but_the_tail(summary.commands_stale, attack.replays, "stale");
    assert_eq!(summary.link_sessions, 4, "one session per robot");
    // And the controller believed no forged datagram.
    assert!(attack.huge_seq_datagrams > 0 && attack.fake_session_datagrams > 0);
    all_but_the_tail(
        summary.datagrams_forged,
        attack.huge_seq_datagrams + attack.fake_session_datagrams,
        "forged datagrams",
    );
    assert!(attack.replayed_datagrams > 0);
    all_but_the_tail(
        outcome.controller.datagrams_reordered,
        attack.replayed_datagrams,
        "replayed datagrams",
    );
    assert!(summary.datagrams_lost < 10, "{}", summary.datagrams_lost);
    let json = serde_json::to_value(&summary).unwrap();
    for key in [
        "commands_forged",
        "commands_stale",
        "datagrams_forged",
        "attack",
    ] {
        assert!(json.get(key).is_some(), "summary.json has {key}");
    }
}

#[test]
fn forged_frames_do_not_keep_robots_alive_after_the_controller_dies() {
    let config = DemoConfig {
        duration_s: Some(8.0),
        kill_controller_at_s: Some(6.0),
        attack: Some(AttackConfig::new(5)),
        ..DemoConfig::new("square", "default", 4)
    };
    let (outcome, summary) = run(&config);
    let kill = summary.controller_kill.expect("the kill is reported");
    assert!(kill.all_stopped_within_watchdog, "{kill:#?}");
    assert!(!kill.robots_stopped_by_watchdog.is_empty());
    let attack = outcome.attack.unwrap();
    all_but_the_tail(summary.commands_forged, attack.forged_frames(), "forged");
    assert!(summary.commands_forged > 0);
}

#[test]
fn the_same_attack_blinds_an_insecure_link() {
    let config = DemoConfig {
        duration_s: Some(8.0),
        insecure_link: true,
        attack: Some(AttackConfig::new(11)),
        ..DemoConfig::new("square", "default", 3)
    };
    let (outcome, summary) = run(&config);
    let attack = outcome.attack.unwrap();
    assert_eq!(summary.link_security, "insecure");
    assert!(!summary.poses_authenticated);
    // After the first forged jump to 0x10000000 every genuine command is
    // stale: the robots no longer obey their controller.
    assert!(
        summary.commands_stale > attack.frames_forwarded / 2,
        "{} stale of {} genuine",
        summary.commands_stale,
        attack.frames_forwarded
    );
}
