//! The final numbers of a run (`summary.json`).
//!
//! Contract fields (issue 9): `formation`, `gains`, `robots` [{`id`,
//! `final_error_mm`, `stalls`, `max_wheel_speed_mps`}],
//! `formation_rms_error_mm`, `settle_time_s`, `frames`, `dropped_frames`,
//! `latency_p99_ms`; the rest are extras.
//!
//! Everything except `latency_p99_ms` and the `timing` object comes from
//! simulated time and the simulator's truth, so a lockstep run with the
//! same seed gives the same summary bit for bit; `latency_p99_ms` and
//! `timing` are wall-clock measurements of this machine.
//!
//! Definitions:
//! - a robot's error is the distance from its true position to its vertex
//!   (where its virtual point ends); the formation error at a time is the
//!   RMS over the robots;
//! - `settle_time_s`: the first capture time from which every robot stays
//!   within `formed_bound_mm` = V_min/K1 + [`FORMED_MARGIN_MM`] of its
//!   vertex to the end (null when the run ends unsettled);
//! - `id_mismatches`: datagram poses that lie nearer another robot's true
//!   position than their own, or farther than [`ID_MATCH_MM`] from it;
//! - `datagrams_lost`: pose datagrams the daemon sent that never reached
//!   the controller, as the smaller of two upper bounds of it
//!   ([`datagrams_lost`]);
//! - `drops`: every count of something lost between the camera and the
//!   robots ([`DropSummary`]).

use std::collections::HashMap;

use padtrack_server::health::SinkHealth;
use padtrack_sim::{Stopped, WorldEvent};
use padtrack_types::{BedPoint, Nanos, RobotId, StepperCommand};
use serde::Serialize;

use crate::{DemoOutcome, FORMED_MARGIN_MM};

/// A tracked pose farther than this from its robot's truth counts as a
/// wrong identity, mm (far above the tracker's sub-millimetre error).
pub const ID_MATCH_MM: f64 = 50.0;
const NS_PER_S: f64 = 1e9;

/// One robot in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotSummary {
    /// The robot's id.
    pub id: u32,
    /// Distance from its true position to its vertex at the end, mm (null without either).
    pub final_error_mm: Option<f64>,
    /// Times a wheel lost synchronism (missed steps).
    pub stalls: u64,
    /// Fastest true wheel speed of the run, either wheel, m/s.
    pub max_wheel_speed_mps: f64,
    /// The vertex it was sent to, (x, y) mm.
    pub vertex_mm: Option<[f64; 2]>,
    /// True pose at the end, (x mm, y mm, θ rad).
    pub final_pose: [f64; 3],
    /// True pose at the start, (x mm, y mm, θ rad).
    pub start_pose: [f64; 3],
    /// Times its watchdog stopped it (no fresh command).
    pub watchdog_stops: u64,
}

/// The gains of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GainsSummary {
    /// The gain set's name (`default`, `paper`).
    pub name: String,
    /// K1, 1/s.
    pub k1: f64,
    /// K2, 1/s.
    pub k2: f64,
    /// K3, 1/s.
    pub k3: f64,
}

/// What happened when the controller was killed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KillSummary {
    /// World time of the kill, s.
    pub killed_at_s: f64,
    /// World time of the last command any robot received, s.
    pub last_command_s: Option<f64>,
    /// The robots' watchdog time-out, s.
    pub watchdog_s: f64,
    /// Robots stopped by their watchdog after the kill.
    pub robots_stopped_by_watchdog: Vec<u32>,
    /// Longest time from a robot's last command to its watchdog stop, s.
    pub slowest_stop_after_last_command_s: Option<f64>,
    /// Every robot at rest at the end, and every stop within the watchdog
    /// time of the last command (plus one world step).
    pub all_stopped_within_watchdog: bool,
}

/// Wall-clock figures of this machine (not repeatable).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingSummary {
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Simulated time over wall-clock time.
    pub speed_vs_real_time: f64,
    /// Median capture → datagram latency, ms.
    pub latency_p50_ms: f64,
    /// Largest capture → datagram latency, ms.
    pub latency_max_ms: f64,
    /// Latency samples the percentiles are of.
    pub latency_samples: usize,
    /// Items each sink dropped because it was slow, by sink name.
    pub sink_dropped: Vec<(String, u64)>,
    /// Each sink's accounting of the frames handed to it (Foxglove, the
    /// recorder): handed = consumed + queue_dropped + failed + after_stop.
    pub sinks: Vec<SinkHealth>,
    /// Frames in the recording (kept by the recorder), when there is one.
    pub frames_recorded: Option<u64>,
    /// Controller messages (commands, formation scene) the recorder had no
    /// room for.
    pub recorder_messages_dropped: u64,
    /// Lockstep waits that ran out before the controller's commands came.
    pub lockstep_timeouts: u64,
}

/// What was lost on the way from the camera to the robots, by stage. The
/// counts that depend on this machine's speed (each sink's queue drops,
/// the frames recorded, the recorder's message drops) are in
/// [`TimingSummary`].
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct DropSummary {
    /// Frames dropped because tracking fell behind (`dropped_frames`).
    pub frames_dropped: u64,
    /// Frames tracking could not process.
    pub frames_failed: u64,
    /// Pose datagrams the daemon could not send.
    pub datagram_send_errors: u64,
    /// Pose datagrams sent that the controller never received
    /// (`datagrams_lost`).
    pub datagrams_lost: u64,
    /// Pose datagrams the controller could not decode.
    pub datagrams_malformed: u64,
    /// Wheel-command frames the controller could not send.
    pub command_send_errors: u64,
    /// Why the recording stopped early (a full disk), when it did.
    pub recording_stopped: Option<String>,
}

/// Pose datagrams lost between the daemon and the controller.
///
/// Two counts bound the true loss from above: the gaps in the sequence
/// numbers the controller saw (`sequence_gaps`; blind to datagrams after
/// the last one it saw, but a single datagram with a forged or corrupt
/// sequence number jumps it to anything up to 2^64) and what the daemon
/// sent less what reached the controller's client (`sent − seen`; also
/// counts the datagrams a killed controller never read). The smaller is
/// the tighter bound; neither can underflow.
pub fn datagrams_lost(sequence_gaps: u64, sent: u64, seen: u64) -> u64 {
    sequence_gaps.min(sent.saturating_sub(seen))
}

/// `summary.json`: the contract fields first, then the extras (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The formation's name.
    pub formation: String,
    /// The gain set's name.
    pub gains: String,
    /// Every robot, by id.
    pub robots: Vec<RobotSummary>,
    /// RMS over the robots of their final error, mm.
    pub formation_rms_error_mm: Option<f64>,
    /// When the formation settled, s (module docs; null when it did not).
    pub settle_time_s: Option<f64>,
    /// Frames the simulated camera produced.
    pub frames: u64,
    /// Frames dropped because tracking fell behind.
    pub dropped_frames: u64,
    /// 99th percentile of the capture → datagram latency, ms (wall clock).
    pub latency_p99_ms: f64,
    // Extras.
    /// Seed of the start poses and the world's random draws.
    pub seed: u64,
    /// Simulated duration of the run, s.
    pub duration_s: f64,
    /// Camera frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Whether the camera was paced on the wall clock (else lockstep).
    pub realtime: bool,
    /// Whether the controller drove robots the tracker only predicted
    /// (`--use-predictions`).
    pub use_predictions: bool,
    /// The gains, with their values.
    pub gain_set: GainsSummary,
    /// V_min/K1, mm.
    pub dead_zone_mm: f64,
    /// The settling bound V_min/K1 + [`FORMED_MARGIN_MM`], mm.
    pub formed_bound_mm: f64,
    /// Whether the formation settled.
    pub formed: bool,
    /// Frames tracked and published.
    pub frames_processed: u64,
    /// Frames tracking could not process.
    pub frames_failed: u64,
    /// Pose datagrams the controller received.
    pub datagrams_received: u64,
    /// Pose datagrams lost on the way ([`datagrams_lost`]).
    pub datagrams_lost: u64,
    /// Command periods of the controller.
    pub command_batches: u64,
    /// Command frames the robots obeyed.
    pub commands_accepted: u64,
    /// Command frames the robots could not decode.
    pub commands_malformed: u64,
    /// Command frames the robots refused as forged: no valid tag under the
    /// key, unauthenticated where a key is required (docs/protocol.md).
    pub commands_forged: u64,
    /// Genuine command frames not newer than the last obeyed (replays).
    pub commands_stale: u64,
    /// Command sessions the robots took over (one per controller start).
    pub link_sessions: u64,
    /// How the robots authenticated commands: `authenticated` (the default)
    /// or `insecure` (`--insecure-link`).
    pub link_security: String,
    /// Whether pose datagrams were tagged and checked.
    pub poses_authenticated: bool,
    /// Pose datagrams the controller refused: bad or missing tag.
    pub datagrams_forged: u64,
    /// Pose datagrams whose seq was too far from the last to be believed.
    pub datagrams_out_of_window: u64,
    /// Genuine pose datagrams of an earlier daemon session (replays).
    pub datagrams_stale_sessions: u64,
    /// What the attacker sent (`--attack`), else null.
    pub attack: Option<crate::adversary::AttackLog>,
    /// Received poses matched to the wrong robot (module docs).
    pub id_mismatches: u64,
    /// Controller periods whose poses included every robot.
    pub frames_with_all_robots: u64,
    /// Stalls of all robots.
    pub stalls: u64,
    /// Contacts between robots (both stopped).
    pub contacts: u64,
    /// Robots stopped at the edge of the bed.
    pub edge_stops: u64,
    /// Watchdog stops of all robots.
    pub watchdog_stops: u64,
    /// What the robots did after [`crate::DemoConfig::kill_controller_at_s`], when given.
    pub controller_kill: Option<KillSummary>,
    /// FNV-1a (64 bit) of every true pose of every frame (the bits of the
    /// f64s): equal digests mean equal trajectories to the last digit.
    pub trajectory_digest: String,
    /// The run hit its wall-clock bound and was stopped early.
    pub timed_out: bool,
    /// Every count of something lost between the camera and the robots.
    pub drops: DropSummary,
    /// Wall-clock figures of this machine.
    pub timing: TimingSummary,
}

/// FNV-1a over 64-bit words.
fn fnv1a(words: impl Iterator<Item = u64>) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h = OFFSET;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(PRIME);
        }
    }
    h
}

fn secs(ns: Nanos) -> f64 {
    ns as f64 / NS_PER_S
}

/// Each robot's distance to its vertex over time: (capture time s, per
/// robot in `ids` order).
pub fn error_series(outcome: &DemoOutcome) -> Vec<(f64, Vec<Option<f64>>)> {
    let ids = outcome.formation.robots();
    let vertex: HashMap<RobotId, BedPoint> =
        outcome.controller.destinations.iter().copied().collect();
    outcome
        .world
        .samples
        .iter()
        .map(|s| {
            let errors = ids
                .iter()
                .map(|id| {
                    let v = vertex.get(id)?;
                    let r = s.robots.iter().find(|r| r.id == *id)?;
                    Some(r.pose.position().distance(v))
                })
                .collect();
            (secs(s.capture_ns), errors)
        })
        .collect()
}

/// RMS of the known errors.
pub fn rms(errors: &[Option<f64>]) -> Option<f64> {
    let known: Vec<f64> = errors.iter().flatten().copied().collect();
    if known.is_empty() || known.len() < errors.len() {
        return None;
    }
    Some((known.iter().map(|e| e * e).sum::<f64>() / known.len() as f64).sqrt())
}

impl Summary {
    /// The summary of a finished run.
    pub fn from_outcome(outcome: &DemoOutcome) -> Self {
        let gains = outcome.gains;
        let wheels = outcome.controller_config.wheels;
        let dead_zone_mm = wheels.v_min_mm_s / gains.k1;
        let formed_bound_mm = dead_zone_mm + FORMED_MARGIN_MM;
        let ids = outcome.formation.robots();
        let events = &outcome.world.events;
        let count = |f: &dyn Fn(&WorldEvent) -> bool| events.iter().filter(|e| f(e)).count() as u64;

        let series = error_series(outcome);
        let last_errors = series.last().map(|(_, e)| e.clone()).unwrap_or_default();
        let settle_time_s = {
            let mut settle = None;
            for (t, errors) in series.iter().rev() {
                let inside = errors
                    .iter()
                    .all(|e| e.is_some_and(|e| e <= formed_bound_mm));
                if inside {
                    settle = Some(*t);
                } else {
                    break;
                }
            }
            settle
        };

        let last = outcome.world.samples.last();
        let first_truth = outcome.world.samples.first();
        let robots: Vec<RobotSummary> = ids
            .iter()
            .enumerate()
            .map(|(i, &id)| {
                let max_wheel_speed_mps = outcome
                    .world
                    .samples
                    .iter()
                    .flat_map(|s| s.robots.iter().filter(|r| r.id == id))
                    .map(|r| r.left_m_s.abs().max(r.right_m_s.abs()))
                    .fold(0.0, f64::max);
                let pose_of = |s: Option<&crate::world_log::WorldSample>| {
                    s.and_then(|s| s.robots.iter().find(|r| r.id == id))
                        .map_or([f64::NAN; 3], |r| {
                            [r.pose.x_mm, r.pose.y_mm, r.pose.theta_rad]
                        })
                };
                let start = outcome
                    .starts
                    .iter()
                    .find(|(r, _)| *r == id)
                    .map(|(_, p)| [p.x_mm, p.y_mm, p.theta_rad]);
                RobotSummary {
                    id: id.0,
                    final_error_mm: last_errors.get(i).copied().flatten(),
                    stalls: count(
                        &|e| matches!(e, WorldEvent::Stall { robot, .. } if *robot == id),
                    ),
                    max_wheel_speed_mps,
                    vertex_mm: outcome
                        .controller
                        .destinations
                        .iter()
                        .find(|(r, _)| *r == id)
                        .map(|(_, p)| [p.x_mm, p.y_mm]),
                    final_pose: pose_of(last),
                    start_pose: start.unwrap_or_else(|| pose_of(first_truth)),
                    watchdog_stops: count(
                        &|e| matches!(e, WorldEvent::WatchdogStop { robot, .. } if *robot == id),
                    ),
                }
            })
            .collect();

        // Identities: every received pose against the truth of its frame.
        let truth: HashMap<Nanos, &crate::world_log::WorldSample> = outcome
            .world
            .samples
            .iter()
            .map(|s| (s.capture_ns, s))
            .collect();
        let mut id_mismatches = 0;
        let mut frames_with_all_robots = 0;
        for step in &outcome.controller.steps {
            if ids
                .iter()
                .all(|id| step.received.iter().any(|p| p.id == *id))
            {
                frames_with_all_robots += 1;
            }
            let Some(sample) = truth.get(&step.time_ns) else {
                continue;
            };
            for received in &step.received {
                let nearest = sample.robots.iter().min_by(|a, b| {
                    let da = a.pose.position().distance(&received.pose.position());
                    let db = b.pose.position().distance(&received.pose.position());
                    da.total_cmp(&db)
                });
                let ok = nearest.is_some_and(|n| {
                    n.id == received.id
                        && n.pose.position().distance(&received.pose.position()) <= ID_MATCH_MM
                });
                if !ok {
                    id_mismatches += 1;
                }
            }
        }

        let controller_kill = outcome.controller.killed_at_ns.map(|killed| {
            let watchdog_ns = outcome.world_config.watchdog_ns;
            let step_ns = outcome.world_config.step_ns;
            let last_command = outcome
                .final_status
                .robots
                .iter()
                .filter_map(|r| r.last_command_ns)
                .max();
            let mut stopped = Vec::new();
            let mut slowest: Option<Nanos> = None;
            let mut within = true;
            for r in &outcome.final_status.robots {
                let stop = events.iter().find_map(|e| match e {
                    WorldEvent::WatchdogStop { time_ns, robot }
                        if *robot == r.id && *time_ns >= killed.saturating_sub(watchdog_ns) =>
                    {
                        Some(*time_ns)
                    }
                    _ => None,
                });
                let at_rest = r.left.command == StepperCommand::Stop
                    && r.right.command == StepperCommand::Stop;
                within &= at_rest;
                if let Some(t) = stop {
                    stopped.push(r.id.0);
                    let after = t.saturating_sub(r.last_command_ns.unwrap_or(0));
                    slowest = Some(slowest.map_or(after, |s| s.max(after)));
                    within &= after <= watchdog_ns + step_ns;
                    within &= r.stopped == Some(Stopped::Watchdog) || r.stopped.is_none();
                }
            }
            KillSummary {
                killed_at_s: secs(killed),
                last_command_s: last_command.map(secs),
                watchdog_s: secs(watchdog_ns),
                robots_stopped_by_watchdog: stopped,
                slowest_stop_after_last_command_s: slowest.map(secs),
                all_stopped_within_watchdog: within,
            }
        });

        let digest = fnv1a(outcome.world.samples.iter().flat_map(|s| {
            s.robots.iter().flat_map(|r| {
                [
                    r.pose.x_mm.to_bits(),
                    r.pose.y_mm.to_bits(),
                    r.pose.theta_rad.to_bits(),
                ]
            })
        }));

        let health = &outcome.pipeline.health;
        let formation_rms_error_mm = rms(&last_errors);
        let formed = robots
            .iter()
            .all(|r| r.final_error_mm.is_some_and(|e| e <= formed_bound_mm));
        let stalls = count(&|e| matches!(e, WorldEvent::Stall { .. }));
        let frames = outcome.world.samples.len() as u64;
        let controller = &outcome.controller;
        let lost = datagrams_lost(
            controller.datagrams_lost,
            health.datagrams_sent,
            controller.datagrams_seen,
        );
        let recorder = health.sinks.iter().find(|s| s.name == "record");
        let drops = DropSummary {
            frames_dropped: health.frames_dropped,
            frames_failed: health.frames_failed,
            datagram_send_errors: health.send_errors,
            datagrams_lost: lost,
            datagrams_malformed: controller.datagrams_malformed,
            command_send_errors: controller.send_errors,
            recording_stopped: recorder.and_then(|r| r.stopped.clone()),
        };
        Summary {
            formation: outcome.formation.name.clone(),
            gains: outcome.config.gains.clone(),
            robots,
            formation_rms_error_mm,
            settle_time_s,
            frames,
            dropped_frames: health.frames_dropped,
            latency_p99_ms: health.total_latency.p99_ms,
            seed: outcome.config.seed,
            duration_s: outcome.duration_s,
            frame_rate_hz: outcome.config.frame_rate_hz,
            realtime: outcome.config.realtime,
            use_predictions: outcome.controller_config.use_predictions,
            gain_set: GainsSummary {
                name: outcome.config.gains.clone(),
                k1: gains.k1,
                k2: gains.k2,
                k3: gains.k3,
            },
            dead_zone_mm,
            formed_bound_mm,
            formed,
            frames_processed: health.frames_processed,
            frames_failed: health.frames_failed,
            datagrams_received: outcome.controller.datagrams,
            datagrams_lost: lost,
            command_batches: outcome.controller.steps.len() as u64,
            commands_accepted: outcome.world.link.accepted,
            commands_malformed: outcome.world.link.malformed,
            commands_forged: outcome.world.link.forged,
            commands_stale: outcome.world.link.stale,
            link_sessions: outcome.world.link.sessions,
            link_security: outcome.link_security.clone(),
            poses_authenticated: outcome.poses_authenticated,
            datagrams_forged: outcome.controller.datagrams_forged,
            datagrams_out_of_window: outcome.controller.datagrams_out_of_window,
            datagrams_stale_sessions: outcome.controller.datagrams_stale_sessions,
            attack: outcome.attack.clone(),
            id_mismatches,
            frames_with_all_robots,
            stalls,
            contacts: count(&|e| matches!(e, WorldEvent::Contact { .. })),
            edge_stops: count(&|e| matches!(e, WorldEvent::EdgeStop { .. })),
            watchdog_stops: count(&|e| matches!(e, WorldEvent::WatchdogStop { .. })),
            controller_kill,
            trajectory_digest: format!("{digest:016x}"),
            timed_out: outcome.timed_out,
            drops,
            timing: TimingSummary {
                wall_time_s: outcome.wall_time_s,
                speed_vs_real_time: if outcome.wall_time_s > 0.0 {
                    outcome.duration_s / outcome.wall_time_s
                } else {
                    0.0
                },
                latency_p50_ms: health.total_latency.p50_ms,
                latency_max_ms: health.total_latency.max_ms,
                latency_samples: outcome.pipeline.latency_samples_ms.len(),
                sink_dropped: health.sink_dropped.clone(),
                sinks: health.sinks.clone(),
                frames_recorded: recorder.map(SinkHealth::kept),
                recorder_messages_dropped: outcome.controller.record_dropped,
                lockstep_timeouts: outcome.world.lockstep_timeouts,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// summary.json once said `datagrams_lost: 18446744073709551115`: that is
    /// 2^64 − 501, the sequence gap a client counts when, after seq 499, one
    /// datagram claims seq 2^64 − 1. The reported figure stays within what
    /// the daemon sent.
    #[test]
    fn a_sequence_jump_cannot_make_the_loss_exceed_what_was_sent() {
        let mut sequence = padtrack_protocol::datagram::SequenceTracker::default();
        for seq in 0..500 {
            sequence.observe(seq);
        }
        sequence.observe(u64::MAX);
        // Genuine datagrams keep coming, now all "late".
        for seq in 500..600 {
            sequence.observe(seq);
        }
        let sent = 600;
        let lost = datagrams_lost(sequence.lost, sent, sequence.received);
        assert!(lost <= sent, "{lost}");
        assert_eq!(lost, 0);
    }

    #[test]
    fn lost_datagrams_are_the_smaller_bound() {
        // Three lost on the way: both bounds agree.
        assert_eq!(datagrams_lost(3, 100, 97), 3);
        // A killed controller stopped reading 250 datagrams early; the
        // sequence saw no gap.
        assert_eq!(datagrams_lost(0, 750, 500), 0);
        // More seen than sent (a stray sender): no underflow.
        assert_eq!(datagrams_lost(0, 10, 12), 0);
        assert_eq!(datagrams_lost(u64::MAX, 0, 0), 0);
    }
}
