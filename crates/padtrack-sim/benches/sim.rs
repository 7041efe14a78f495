//! Speed of the test bed: one 768×576 frame with 4 robots in the realistic
//! profile (target ≤ 2 ms) and one world step of 4 robots (target ≤ 2 µs).
//!
//! `cargo bench -p padtrack-sim --bench sim`

#![allow(clippy::expect_used)] // a bench set-up failure should abort the bench

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use padtrack_sim::{
    ClutterItem, Profile, RenderConfig, Renderer, World, WorldConfig, quantise_speed,
};
use padtrack_types::{BedPose, RobotId, WheelCommand};

/// Four robots driving circles of radius 135 mm, far from each other and
/// the edges, with the watchdog out of the way.
fn circling_world() -> World {
    let config = WorldConfig {
        watchdog_ns: u64::MAX / 4,
        ..WorldConfig::default()
    };
    let mut world = World::new(config, 1).expect("valid config");
    let left = quantise_speed(0.05).command;
    let right = quantise_speed(0.1).command;
    for (i, (x, y)) in [
        (500.0, 500.0),
        (1900.0, 500.0),
        (500.0, 1300.0),
        (1900.0, 1300.0),
    ]
    .into_iter()
    .enumerate()
    {
        let id = RobotId(i as u32);
        world
            .add_robot(id, BedPose::new(x, y, 0.7 * i as f64))
            .expect("robots apart");
        world
            .apply(&WheelCommand {
                robot: id,
                seq: 0,
                left,
                right,
            })
            .expect("valid command");
    }
    world
}

fn bench_render(c: &mut Criterion) {
    let config = RenderConfig::profile(Profile::Realistic);
    let mut renderer = Renderer::new(config.clone(), 1).expect("valid profile");
    let mut frame = vec![0u8; renderer.frame_len()];
    let mut world = circling_world();
    world.advance_to(50_000_000);
    let capture = world.time_ns() - config.exposure_ns / 2;
    let mut seq = 0u64;
    c.bench_function("render_768x576_4_robots_realistic", |b| {
        b.iter(|| {
            seq += 1;
            black_box(
                renderer
                    .render(&world, capture, seq, &mut frame)
                    .expect("in history"),
            )
        })
    });

    let avoid: Vec<_> = world.robots().iter().map(|r| r.pose.position()).collect();
    renderer.set_clutter(ClutterItem::random_set(
        8,
        2,
        [2480.0, 1800.0],
        65.0,
        &config.palette,
        &avoid,
        150.0,
    ));
    c.bench_function("render_768x576_4_robots_realistic_clutter8", |b| {
        b.iter(|| {
            seq += 1;
            black_box(
                renderer
                    .render(&world, capture, seq, &mut frame)
                    .expect("in history"),
            )
        })
    });

    let mut ideal = Renderer::new(RenderConfig::profile(Profile::Ideal), 1).expect("valid");
    c.bench_function("render_768x576_4_robots_ideal", |b| {
        b.iter(|| {
            seq += 1;
            black_box(
                ideal
                    .render(&world, world.time_ns(), seq, &mut frame)
                    .expect("now"),
            )
        })
    });
}

fn bench_world(c: &mut Criterion) {
    let mut world = circling_world();
    c.bench_function("world_step_4_robots", |b| {
        b.iter(|| {
            world.step();
            black_box(world.time_ns())
        })
    });
}

criterion_group!(benches, bench_render, bench_world);
criterion_main!(benches);
