//! `report.html`: one self-contained page (inline SVG, no scripts, no
//! external resources) with the bed seen from above (segments, vertices,
//! virtual points' paths, every robot's trajectory), each robot's left and
//! right wheel speeds over time (as the paper's velocity figures), all
//! headings over time, the formation error over time, the tracker's latency
//! histogram with the frame drops, and the final numbers.

use std::fmt::Write as _;

use padtrack_report::chart::{Bar, LegendPosition};
use padtrack_report::{
    AxisSpec, Chart, Colour, Layer, Mark, Page, escape_html, fmt_opt, padded_range,
};
use padtrack_types::RobotId;

use crate::error::Result;
use crate::scene::robot_colour;
use crate::summary::{Summary, error_series, rms};
use crate::{DemoOutcome, FORMED_MARGIN_MM};

/// Width of every plot, px.
pub const PLOT_WIDTH_PX: u32 = 1000;
/// Height of the time plots, px.
const TIME_PLOT_HEIGHT_PX: u32 = 260;
/// Histogram bins of the latency plot.
const LATENCY_BINS: usize = 40;
const NS_PER_S: f64 = 1e9;
/// Colour of the guide lines of the time plots.
const GUIDE_COLOUR: Colour = Colour::GREY;
/// Colour of the bed's segments.
const SEGMENT_COLOUR: Colour = Colour::rgb(150, 150, 150);
/// Colour of the latency bars.
const BAR_COLOUR: Colour = Colour::rgb(70, 110, 170);
/// This report's rules beside padtrack-report's shared stylesheet.
const STYLE: &str = "body{max-width:1040px}th,td{text-align:left}th{background:none}";

fn rgb(id: RobotId) -> Colour {
    let (r, g, b) = robot_colour(id);
    Colour::rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// A named line of a time plot.
struct Line {
    label: String,
    colour: Colour,
    width: u32,
    points: Vec<(f64, f64)>,
}

fn time_plot(
    caption: &str,
    y_desc: &str,
    t_end: f64,
    lines: &[Line],
    guides: &[(f64, &str)],
) -> Result<String> {
    let values = lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.1))
        .chain(guides.iter().map(|g| g.0));
    let (lo, hi) = padded_range(values);
    let t_end = if t_end > 0.0 { t_end } else { 1.0 };
    let mut chart = Chart::new(
        (PLOT_WIDTH_PX, TIME_PLOT_HEIGHT_PX),
        caption,
        AxisSpec::linear("t (s)").fixed(0.0, t_end),
        AxisSpec::linear(y_desc).fixed(lo, hi),
    );
    chart.x_label_area_px = 34;
    for &(value, label) in guides {
        chart = chart.layer(
            Layer::new(
                Mark::HorizontalLine {
                    y: value,
                    width_px: 1,
                    dash_px: None,
                },
                GUIDE_COLOUR,
            )
            .labelled(label),
        );
    }
    for line in lines {
        chart = chart.layer(
            Layer::new(Mark::line(line.points.clone(), line.width), line.colour)
                .labelled(line.label.as_str()),
        );
    }
    Ok(chart.to_svg()?)
}

fn bed_plot(outcome: &DemoOutcome) -> Result<String> {
    let w = outcome.world_config.bed_width_mm;
    let h = outcome.world_config.bed_height_mm;
    let plot_h = (f64::from(PLOT_WIDTH_PX) * h / w) as u32 + 40;
    let ids = outcome.formation.robots();
    let formation = &outcome.formation;
    let mut chart = Chart::new(
        (PLOT_WIDTH_PX, plot_h),
        "the bed from above: segments (grey), vertices (+), virtual points (thin), trajectories (thick; o start, ● end)",
        AxisSpec::linear("x (mm)").fixed(0.0, w),
        AxisSpec::linear("y (mm)").fixed(0.0, h),
    )
    .legend_at(LegendPosition::UpperLeft);
    chart.caption_font_px = 15;
    chart.label_font_px = 11;
    chart.x_label_area_px = 30;
    chart.y_label_area_px = 50;
    chart.minor_grid = Some(Colour::rgb(245, 245, 245));
    for segment in &formation.segments {
        let length = segment.shape.length_mm();
        let points = (0..=64)
            .map(|k| {
                let p = segment.shape.point_at(length * f64::from(k) / 64.0);
                (p.x_mm, p.y_mm)
            })
            .collect();
        chart = chart.layer(Layer::new(Mark::line(points, 5), SEGMENT_COLOUR));
    }
    chart = chart
        .layer(Layer::new(
            Mark::Crosses {
                points: formation
                    .vertices
                    .iter()
                    .map(|v| (v.point.x_mm, v.point.y_mm))
                    .collect(),
                size_px: 8,
                width_px: 2,
            },
            Colour::BLACK,
        ))
        .layer(Layer::new(
            Mark::Texts {
                items: formation
                    .vertices
                    .iter()
                    .map(|v| ((v.point.x_mm + 25.0, v.point.y_mm + 60.0), v.name.clone()))
                    .collect(),
                font_px: 13,
                offset_px: (0, 0),
            },
            Colour::BLACK,
        ));
    // Body radius in pixels of this plot.
    let body_px = {
        let scale = f64::from(PLOT_WIDTH_PX - 70) / w;
        (outcome.world_config.body_radius_mm() * scale).max(0.0) as u32
    };
    for &id in &ids {
        let colour = rgb(id);
        let goals = outcome
            .controller
            .steps
            .iter()
            .filter_map(|s| {
                s.robots
                    .iter()
                    .find(|r| r.robot == id)
                    .and_then(|r| r.goal)
                    .map(|g| (g.x_mm, g.y_mm))
            })
            .collect();
        chart = chart.layer(Layer::new(Mark::line(goals, 1), colour.with_opacity(0.5)));
        let path: Vec<(f64, f64)> = outcome
            .world
            .samples
            .iter()
            .filter_map(|s| s.robots.iter().find(|r| r.id == id))
            .map(|r| (r.pose.x_mm, r.pose.y_mm))
            .collect();
        let ends = path.first().copied().zip(path.last().copied());
        chart =
            chart.layer(Layer::new(Mark::line(path, 3), colour).labelled(format!("robot {id}")));
        if let Some((first, last)) = ends {
            chart = chart
                .layer(Layer::new(
                    Mark::Points {
                        points: vec![first],
                        radius_px: body_px,
                        filled: false,
                        stroke_px: 2,
                    },
                    colour,
                ))
                .layer(Layer::new(
                    Mark::points(vec![last], body_px),
                    colour.with_opacity(0.35),
                ))
                .layer(Layer::new(
                    Mark::Texts {
                        items: vec![((first.0 + 10.0, first.1 + 10.0), format!("{id}"))],
                        font_px: 14,
                        offset_px: (0, 0),
                    },
                    Colour::BLACK,
                ));
        }
    }
    Ok(chart.to_svg()?)
}

fn latency_plot(samples_ms: &[f64]) -> Result<String> {
    let mut sorted: Vec<f64> = samples_ms
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    sorted.sort_by(f64::total_cmp);
    // The top percent is drawn in the last bin so the bulk stays readable.
    let top = sorted
        .get((sorted.len() as f64 * 0.99) as usize)
        .or(sorted.last())
        .copied()
        .unwrap_or(1.0)
        .max(1e-3)
        * 1.2;
    let width = top / LATENCY_BINS as f64;
    let mut counts = [0u32; LATENCY_BINS];
    for v in &sorted {
        let bin = ((v / width) as usize).min(LATENCY_BINS - 1);
        counts[bin] += 1;
    }
    let y_max = f64::from(counts.iter().copied().max().unwrap_or(1).max(1)) * 1.1;
    let bars = counts
        .iter()
        .enumerate()
        .map(|(i, &c)| Bar {
            x0: i as f64 * width,
            x1: (i + 1) as f64 * width,
            height: f64::from(c),
        })
        .collect();
    let mut chart = Chart::new(
        (PLOT_WIDTH_PX, TIME_PLOT_HEIGHT_PX),
        "frame handed to the pipeline → pose datagram sent (last bin: everything above)",
        AxisSpec::linear("latency (ms)").fixed(0.0, top),
        AxisSpec::linear("frames").fixed(0.0, y_max),
    )
    .layer(Layer::new(
        Mark::Bars {
            bars,
            fill_fraction: 0.92,
        },
        BAR_COLOUR,
    ));
    chart.caption_font_px = 15;
    chart.x_label_area_px = 34;
    Ok(chart.to_svg()?)
}

/// Unwraps an angle series so it has no 2π jumps.
fn unwrap(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(points.len());
    let mut offset = 0.0;
    let mut previous: Option<f64> = None;
    for &(t, a) in points {
        if let Some(p) = previous {
            let d = a - p;
            if d > std::f64::consts::PI {
                offset -= std::f64::consts::TAU;
            } else if d < -std::f64::consts::PI {
                offset += std::f64::consts::TAU;
            }
        }
        previous = Some(a);
        out.push((t, a + offset));
    }
    out
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "<span class=\"yes\">yes</span>"
    } else {
        "<span class=\"no\">no</span>"
    }
}

/// The report page.
pub fn render_html(outcome: &DemoOutcome, summary: &Summary) -> Result<String> {
    let ids = outcome.formation.robots();
    let t_end = outcome.duration_s;
    let title = format!(
        "padtrack demo: {} with the {} gains, seed {}",
        summary.formation, summary.gains, summary.seed
    );
    let mut html = Page::new(&title, STYLE);
    html.heading(&title);
    let _ = writeln!(
        html,
        "<p class=\"note\">{} robots at random scattered starts on the simulated bed (sim:realistic camera, {} fps, {} s simulated, {}), tracked by padtrack's pipeline, poses sent as UDP datagrams to the formation controller, wheel commands back over the robot link. Gains K1 = {}, K2 = {}, K3 = {:.4} (1/s); dead zone V<sub>min</sub>/K1 = {:.1} mm.</p>",
        ids.len(),
        summary.frame_rate_hz,
        summary.duration_s,
        if summary.realtime {
            "paced in real time"
        } else {
            "in lockstep, faster than real time"
        },
        summary.gain_set.k1,
        summary.gain_set.k2,
        summary.gain_set.k3,
        summary.dead_zone_mm,
    );

    // Final numbers first: what a reader wants to know.
    html.section("Final numbers");
    html.push_html("<table>");
    let mut row = |k: &str, v: String| {
        let _ = write!(html, "<tr><th>{}</th><td>{v}</td></tr>", escape_html(k));
    };
    row(
        &format!(
            "formed (every robot within V_min/K1 + {FORMED_MARGIN_MM} mm = {:.1} mm of its vertex)",
            summary.formed_bound_mm
        ),
        verdict(summary.formed).to_owned(),
    );
    row(
        "formation RMS error at the end",
        format!("{} mm", fmt_opt(summary.formation_rms_error_mm, 2)),
    );
    row(
        "settle time",
        summary
            .settle_time_s
            .map_or_else(|| "not settled".to_owned(), |t| format!("{t:.2} s")),
    );
    row(
        "frames rendered / tracked / dropped / failed",
        format!(
            "{} / {} / {} / {}",
            summary.frames, summary.frames_processed, summary.dropped_frames, summary.frames_failed
        ),
    );
    row(
        "frames with every robot tracked",
        format!(
            "{} of {}",
            summary.frames_with_all_robots, summary.command_batches
        ),
    );
    row("identity mismatches", summary.id_mismatches.to_string());
    row(
        "stalls / contacts / edge stops / watchdog stops",
        format!(
            "{} / {} / {} / {}",
            summary.stalls, summary.contacts, summary.edge_stops, summary.watchdog_stops
        ),
    );
    row(
        "pose datagrams received / lost; commands applied",
        format!(
            "{} / {}; {}",
            summary.datagrams_received, summary.datagrams_lost, summary.commands_accepted
        ),
    );
    row(
        "robot link",
        format!(
            "{}; refused: {} forged, {} stale, {} malformed",
            summary.link_security,
            summary.commands_forged,
            summary.commands_stale,
            summary.commands_malformed
        ),
    );
    row(
        "pose datagrams refused",
        format!(
            "{} forged, {} out of window, {} of an earlier session ({})",
            summary.datagrams_forged,
            summary.datagrams_out_of_window,
            summary.datagrams_stale_sessions,
            if summary.poses_authenticated {
                "tagged"
            } else {
                "not tagged"
            }
        ),
    );
    row(
        "tracker latency p50 / p99 / max",
        format!(
            "{:.3} / {:.3} / {:.3} ms",
            summary.timing.latency_p50_ms, summary.latency_p99_ms, summary.timing.latency_max_ms
        ),
    );
    row(
        "wall time",
        format!(
            "{:.1} s ({:.1}× real time)",
            summary.timing.wall_time_s, summary.timing.speed_vs_real_time
        ),
    );
    if let Some(kill) = &summary.controller_kill {
        row(
            "controller killed at",
            format!(
                "{:.2} s; robots stopped by their watchdog: {:?}; slowest stop {} s after its last command (watchdog {} s); all stopped in time: {}",
                kill.killed_at_s,
                kill.robots_stopped_by_watchdog,
                fmt_opt(kill.slowest_stop_after_last_command_s, 3),
                kill.watchdog_s,
                verdict(kill.all_stopped_within_watchdog)
            ),
        );
    }
    row("trajectory digest", summary.trajectory_digest.clone());
    html.push_html("</table>\n<table><tr><th>robot</th><th>start (x, y, θ)</th><th>vertex</th><th>end (x, y, θ)</th><th>final error</th><th>max wheel speed</th><th>stalls</th></tr>");
    for r in &summary.robots {
        let pose = |p: [f64; 3]| format!("{:.0}, {:.0} mm, {:.2} rad", p[0], p[1], p[2]);
        let _ = write!(
            html,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} mm</td><td>{:.3} m/s</td><td>{}</td></tr>",
            r.id,
            pose(r.start_pose),
            r.vertex_mm.map_or_else(
                || "—".to_owned(),
                |v| format!("{:.0}, {:.0} mm", v[0], v[1])
            ),
            pose(r.final_pose),
            fmt_opt(r.final_error_mm, 1),
            r.max_wheel_speed_mps,
            r.stalls
        );
    }
    html.push_html("</table>\n");

    html.section("The bed");
    html.push_html(&bed_plot(outcome)?);

    html.section("Formation error");
    let series = error_series(outcome);
    let mut lines: Vec<Line> = ids
        .iter()
        .enumerate()
        .map(|(i, &id)| Line {
            label: format!("robot {id}"),
            colour: rgb(id),
            width: 1,
            points: series
                .iter()
                .filter_map(|(t, e)| e.get(i).copied().flatten().map(|e| (*t, e)))
                .collect(),
        })
        .collect();
    lines.push(Line {
        label: "RMS".into(),
        colour: Colour::BLACK,
        width: 2,
        points: series
            .iter()
            .filter_map(|(t, e)| rms(e).map(|r| (*t, r)))
            .collect(),
    });
    let bound_label = format!("V_min/K1 + {FORMED_MARGIN_MM} mm");
    html.push_html(&time_plot(
        &format!(
            "distance of each robot to its vertex (travel starts at {} s)",
            outcome.formation.approach_s
        ),
        "error (mm)",
        t_end,
        &lines,
        &[(summary.formed_bound_mm, bound_label.as_str())],
    )?);

    html.section("Wheel speeds");
    html.push_html("<p class=\"note\">Actual wheel rim speeds in the simulator (stepper quantisation and each motor's gain error included), as in the paper's velocity figures.</p>\n");
    for &id in &ids {
        let wheel = |left: bool| -> Vec<(f64, f64)> {
            outcome
                .world
                .samples
                .iter()
                .filter_map(|s| {
                    let r = s.robots.iter().find(|r| r.id == id)?;
                    let v = if left { r.left_m_s } else { r.right_m_s };
                    Some((s.capture_ns as f64 / NS_PER_S, v))
                })
                .collect()
        };
        let c = rgb(id);
        let lines = [
            Line {
                label: "left".into(),
                colour: c,
                width: 2,
                points: wheel(true),
            },
            Line {
                label: "right".into(),
                colour: Colour::rgb(40, 40, 40),
                width: 1,
                points: wheel(false),
            },
        ];
        html.push_html(&time_plot(
            &format!("robot {id}: left and right wheel speed"),
            "speed (m/s)",
            t_end,
            &lines,
            &[],
        )?);
    }

    html.section("Headings");
    let lines: Vec<Line> = ids
        .iter()
        .map(|&id| {
            let raw: Vec<(f64, f64)> = outcome
                .world
                .samples
                .iter()
                .filter_map(|s| {
                    let r = s.robots.iter().find(|r| r.id == id)?;
                    Some((s.capture_ns as f64 / NS_PER_S, r.pose.theta_rad))
                })
                .collect();
            Line {
                label: format!("robot {id}"),
                colour: rgb(id),
                width: 2,
                points: unwrap(&raw),
            }
        })
        .collect();
    html.push_html(&time_plot(
        "every robot's heading θ (unwrapped)",
        "θ (rad)",
        t_end,
        &lines,
        &[],
    )?);

    html.section("Tracking");
    let health = &outcome.pipeline.health;
    let _ = writeln!(
        html,
        "<p class=\"note\">{} frames in, {} tracked, {} dropped because tracking fell behind, {} failed; sink drops {:?}. Latency over the last {} frames: p50 {:.3} ms, p99 {:.3} ms.</p>",
        health.frames_in,
        health.frames_processed,
        health.frames_dropped,
        health.frames_failed,
        health.sink_dropped,
        outcome.pipeline.latency_samples_ms.len(),
        health.total_latency.p50_ms,
        health.total_latency.p99_ms,
    );
    html.push_html(&latency_plot(&outcome.pipeline.latency_samples_ms)?);
    let _ = writeln!(
        html,
        "<p class=\"note\">Recording: open the MCAP in Foxglove (topics /camera/image/compressed, /padtrack/poses, /padtrack/annotations, /padtrack/commands, /padtrack/formation). Bed {} × {} mm.</p>",
        outcome.world_config.bed_width_mm, outcome.world_config.bed_height_mm
    );
    Ok(html.finish())
}
