//! `report.html`: one self-contained page (inline SVG, no scripts, no
//! external resources) with the bed seen from above (segments, vertices,
//! virtual points' paths, every robot's trajectory), each robot's left and
//! right wheel speeds over time (as the paper's velocity figures), all
//! headings over time, the formation error over time, the tracker's latency
//! histogram with the frame drops, and the final numbers.

use std::fmt::Write as _;

use plotters::coord::Shift;
use plotters::prelude::*;

use padtrack_types::RobotId;

use crate::error::{Error, Result};
use crate::scene::robot_colour;
use crate::summary::{Summary, error_series, rms};
use crate::{DemoOutcome, FORMED_MARGIN_MM};

/// Width of every plot, px.
pub const PLOT_WIDTH_PX: u32 = 1000;
/// Height of the time plots, px.
const TIME_PLOT_HEIGHT_PX: u32 = 260;
/// Histogram bins of the latency plot.
const LATENCY_BINS: usize = 40;
const FONT: &str = "sans-serif";
const NS_PER_S: f64 = 1e9;

const STYLE: &str = "body{font-family:sans-serif;margin:24px auto;max-width:1040px;color:#222}\
h1{font-size:24px}h2{font-size:18px;margin-top:28px;border-bottom:1px solid #ddd}\
table{border-collapse:collapse;margin:8px 0}td,th{padding:3px 10px;border-bottom:1px solid #eee;text-align:left}\
.ok{color:#1a7f37;font-weight:bold}.bad{color:#c62828;font-weight:bold}.note{color:#555;font-size:14px}\
svg{display:block;margin:6px 0}";

fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn rgb(id: RobotId) -> RGBColor {
    let (r, g, b) = robot_colour(id);
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

fn plot_error(name: &'static str) -> impl Fn(String) -> Error {
    move |e| Error::Report(format!("{name} plot: {e}"))
}

fn svg_plot(
    name: &'static str,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> std::result::Result<(), String>,
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| plot_error(name)(e.to_string()))?;
        draw(&root).map_err(plot_error(name))?;
        root.present()
            .map_err(|e| plot_error(name)(e.to_string()))?;
    }
    Ok(svg)
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (0.0, 1.0)
    };
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// A named line of a time plot.
struct Line {
    label: String,
    colour: RGBColor,
    width: u32,
    points: Vec<(f64, f64)>,
}

fn time_plot(
    name: &'static str,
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
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (lo, hi) = padded(lo, hi);
    let t_end = if t_end > 0.0 { t_end } else { 1.0 };
    svg_plot(name, (PLOT_WIDTH_PX, TIME_PLOT_HEIGHT_PX), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, (FONT, 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(y_desc)
            .label_style((FONT, 12))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        for &(value, label) in guides {
            let grey = RGBColor(120, 120, 120);
            chart
                .draw_series(LineSeries::new(
                    [(0.0, value), (t_end, value)],
                    grey.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?
                .label(label.to_owned())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], grey));
        }
        for line in lines {
            let colour = line.colour;
            chart
                .draw_series(LineSeries::new(
                    line.points.iter().copied(),
                    colour.stroke_width(line.width),
                ))
                .map_err(|e| e.to_string())?
                .label(line.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .draw()
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

fn bed_plot(outcome: &DemoOutcome) -> Result<String> {
    let w = outcome.world_config.bed_width_mm;
    let h = outcome.world_config.bed_height_mm;
    let plot_h = (f64::from(PLOT_WIDTH_PX) * h / w) as u32 + 40;
    let ids = outcome.formation.robots();
    let formation = &outcome.formation;
    svg_plot("bed", (PLOT_WIDTH_PX, plot_h), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                "the bed from above: segments (grey), vertices (+), virtual points (thin), trajectories (thick; o start, ● end)",
                (FONT, 15),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..w, 0.0..h)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .label_style((FONT, 11))
            .light_line_style(RGBColor(245, 245, 245))
            .draw()
            .map_err(|e| e.to_string())?;
        let grey = RGBColor(150, 150, 150);
        for segment in &formation.segments {
            let length = segment.shape.length_mm();
            let points = (0..=64).map(|k| {
                let p = segment.shape.point_at(length * f64::from(k) / 64.0);
                (p.x_mm, p.y_mm)
            });
            chart
                .draw_series(LineSeries::new(points, grey.stroke_width(5)))
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(
                formation
                    .vertices
                    .iter()
                    .map(|v| Cross::new((v.point.x_mm, v.point.y_mm), 8, BLACK.stroke_width(2))),
            )
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(formation.vertices.iter().map(|v| {
                Text::new(
                    v.name.clone(),
                    (v.point.x_mm + 25.0, v.point.y_mm + 60.0),
                    (FONT, 13),
                )
            }))
            .map_err(|e| e.to_string())?;
        let body_px = {
            // Body radius in pixels of this plot.
            let scale = f64::from(PLOT_WIDTH_PX - 70) / w;
            (outcome.world_config.body_radius_mm() * scale) as i32
        };
        for &id in &ids {
            let colour = rgb(id);
            let goals = outcome.controller.steps.iter().filter_map(|s| {
                s.robots
                    .iter()
                    .find(|r| r.robot == id)
                    .and_then(|r| r.goal)
                    .map(|g| (g.x_mm, g.y_mm))
            });
            chart
                .draw_series(LineSeries::new(goals, colour.mix(0.5).stroke_width(1)))
                .map_err(|e| e.to_string())?;
            let path: Vec<(f64, f64)> = outcome
                .world
                .samples
                .iter()
                .filter_map(|s| s.robots.iter().find(|r| r.id == id))
                .map(|r| (r.pose.x_mm, r.pose.y_mm))
                .collect();
            chart
                .draw_series(LineSeries::new(
                    path.iter().copied(),
                    colour.stroke_width(3),
                ))
                .map_err(|e| e.to_string())?
                .label(format!("robot {id}"))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(3))
                });
            if let (Some(&first), Some(&last)) = (path.first(), path.last()) {
                chart
                    .draw_series([
                        Circle::new(first, body_px, colour.stroke_width(2)),
                        Circle::new(last, body_px, colour.mix(0.35).filled()),
                    ])
                    .map_err(|e| e.to_string())?;
                chart
                    .draw_series([Text::new(
                        format!("{id}"),
                        (first.0 + 10.0, first.1 + 10.0),
                        (FONT, 14),
                    )])
                    .map_err(|e| e.to_string())?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .draw()
            .map_err(|e| e.to_string())?;
        Ok(())
    })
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
    svg_plot("latency", (PLOT_WIDTH_PX, TIME_PLOT_HEIGHT_PX), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                "frame handed to the pipeline → pose datagram sent (last bin: everything above)",
                (FONT, 15),
            )
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..top, 0.0..y_max)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("latency (ms)")
            .y_desc("frames")
            .label_style((FONT, 12))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        let bar = RGBColor(70, 110, 170);
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &c)| {
                let x0 = i as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width * 0.92, f64::from(c))], bar.filled())
            }))
            .map_err(|e| e.to_string())?;
        Ok(())
    })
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

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".to_owned(), |v| format!("{v:.digits$}"))
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "<span class=\"ok\">yes</span>"
    } else {
        "<span class=\"bad\">no</span>"
    }
}

/// The report page.
pub fn render_html(outcome: &DemoOutcome, summary: &Summary) -> Result<String> {
    let ids = outcome.formation.robots();
    let t_end = outcome.duration_s;
    let mut html = String::new();
    let title = format!(
        "padtrack demo: {} with the {} gains, seed {}",
        summary.formation, summary.gains, summary.seed
    );
    let _ = write!(
        html,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>\n<h1>{}</h1>\n",
        escape_html(&title),
        escape_html(&title)
    );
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
    html.push_str("<h2>Final numbers</h2>\n<table>");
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
    html.push_str("</table>\n<table><tr><th>robot</th><th>start (x, y, θ)</th><th>vertex</th><th>end (x, y, θ)</th><th>final error</th><th>max wheel speed</th><th>stalls</th></tr>");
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
    html.push_str("</table>\n");

    html.push_str("<h2>The bed</h2>\n");
    html.push_str(&bed_plot(outcome)?);

    html.push_str("<h2>Formation error</h2>\n");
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
        colour: BLACK,
        width: 2,
        points: series
            .iter()
            .filter_map(|(t, e)| rms(e).map(|r| (*t, r)))
            .collect(),
    });
    let bound_label = format!("V_min/K1 + {FORMED_MARGIN_MM} mm");
    html.push_str(&time_plot(
        "formation error",
        &format!(
            "distance of each robot to its vertex (travel starts at {} s)",
            outcome.formation.approach_s
        ),
        "error (mm)",
        t_end,
        &lines,
        &[(summary.formed_bound_mm, bound_label.as_str())],
    )?);

    html.push_str("<h2>Wheel speeds</h2>\n<p class=\"note\">Actual wheel rim speeds in the simulator (stepper quantisation and each motor's gain error included), as in the paper's velocity figures.</p>\n");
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
                colour: RGBColor(40, 40, 40),
                width: 1,
                points: wheel(false),
            },
        ];
        html.push_str(&time_plot(
            "wheel speeds",
            &format!("robot {id}: left and right wheel speed"),
            "speed (m/s)",
            t_end,
            &lines,
            &[],
        )?);
    }

    html.push_str("<h2>Headings</h2>\n");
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
    html.push_str(&time_plot(
        "headings",
        "every robot's heading θ (unwrapped)",
        "θ (rad)",
        t_end,
        &lines,
        &[],
    )?);

    html.push_str("<h2>Tracking</h2>\n");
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
    html.push_str(&latency_plot(&outcome.pipeline.latency_samples_ms)?);
    let _ = write!(
        html,
        "<p class=\"note\">Recording: open the MCAP in Foxglove (topics /camera/image/compressed, /padtrack/poses, /padtrack/annotations, /padtrack/commands, /padtrack/formation). Bed {} × {} mm.</p>\n</body></html>\n",
        outcome.world_config.bed_width_mm, outcome.world_config.bed_height_mm
    );
    Ok(html)
}
