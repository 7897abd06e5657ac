//! Criterion benchmarks of the hot paths: one LiDAR scan, frontier extraction on 250x250, one
//! belief-graph update, one nearest-frontier decision, one whole nearest-frontier episode on a
//! 250x250 room map; obstacle growth (`robot_radius`) on a SLAM-sized 4000x4000 map. Target (not
//! a test): the whole episode under 50 ms median on one core.

use cogniplan::graph::BeliefGraph;
use cogniplan::map::Cell;
use cogniplan::map::frontier::{Rect, frontiers};
use cogniplan::plan::{Task, make_planner};
use cogniplan::sim::worlds::{WorldSpec, generate};
use cogniplan::sim::{Episode, EpisodeConfig, LayoutKind, Lidar};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// A room map and an episode advanced `steps` steps with the nearest planner.
fn mid_episode(steps: usize) -> Episode {
    let world = generate(&WorldSpec::new(LayoutKind::Room, 1_000_000)).expect("world");
    let mut ep = Episode::new(world, EpisodeConfig::new(Task::Explore)).expect("episode");
    let mut p = make_planner("nearest", Task::Explore).expect("planner");
    for _ in 0..steps {
        if ep.is_done() {
            break;
        }
        let d = p.plan(&ep.context()).expect("plan");
        ep.apply(&d).expect("apply");
    }
    ep
}

fn benches(c: &mut Criterion) {
    let world = generate(&WorldSpec::new(LayoutKind::Room, 1_000_000)).expect("world");
    let lidar = Lidar::default();
    c.bench_function("lidar_scan_720_rays", |b| {
        b.iter(|| {
            let mut belief = world.grid.like(Cell::Unknown);
            black_box(lidar.scan(&world.grid, &mut belief, world.start).len())
        })
    });
    let table = cogniplan::sim::lidar::RayTable::new(&lidar, world.grid.width()).expect("table");
    c.bench_function("lidar_scan_720_rays_table", |b| {
        b.iter(|| {
            let mut belief = world.grid.like(Cell::Unknown);
            black_box(
                lidar
                    .scan_table(&table, &world.grid, &mut belief, world.start)
                    .len(),
            )
        })
    });
    let ep = mid_episode(20);
    let belief = ep.belief().clone();
    c.bench_function("frontiers_250x250", |b| {
        b.iter(|| black_box(frontiers(&belief, Rect::of_grid(&belief), ep.world().start).len()))
    });
    // One graph update: replay an episode's beliefs into a fresh graph up to step 19, then time
    // the update of step 20 on a clone.
    let before = mid_episode(19);
    let after = mid_episode(20);
    c.bench_function("belief_graph_update", |b| {
        b.iter_batched(
            || before.graph().expect("graph").clone(),
            |mut g: BeliefGraph| {
                g.visit(after.robot());
                g.update(after.belief(), after.robot());
                black_box(g.len())
            },
            criterion::BatchSize::SmallInput,
        )
    });
    let mut nearest = make_planner("nearest", Task::Explore).expect("planner");
    c.bench_function("nearest_decision", |b| {
        b.iter(|| black_box(nearest.plan(&ep.context()).expect("plan")))
    });
    let mut g = c.benchmark_group("episode");
    g.sample_size(20);
    g.bench_function("nearest_episode_room_250x250", |b| {
        b.iter(|| {
            let mut e =
                Episode::new(world.clone(), EpisodeConfig::new(Task::Explore)).expect("episode");
            let mut p = make_planner("nearest", Task::Explore).expect("planner");
            black_box(e.run(p.as_mut()).expect("run").0)
        })
    });
    g.finish();
    // The room map at 0.05 m (each 0.4 m cell as 8x8 cells, 2000x2000), tiled 2x2 to
    // 4000x4000, grown by a 0.3 m robot radius (6 cells), with the robot's disc kept.
    let (w, h) = (world.grid.width(), world.grid.height());
    let fine = cogniplan::map::OccupancyGrid::from_cells(
        16 * w,
        16 * h,
        0.05,
        [0.0, 0.0],
        (0..256 * w * h)
            .map(|i| {
                let (x, y) = ((i % (16 * w)) / 8 % w, (i / (16 * w)) / 8 % h);
                world.grid.cells()[y * w + x]
            })
            .collect(),
    )
    .expect("fine map");
    let robot = cogniplan::map::Pos::new(8 * world.start.x + 4, 8 * world.start.y + 4);
    let mut g = c.benchmark_group("inflate");
    g.sample_size(10);
    g.bench_function("inflate_4000x4000_r6", |b| {
        b.iter(|| black_box(cogniplan::map::distance::inflate(&fine, 6.0, &[robot]).width()))
    });
    g.finish();
}

criterion_group!(core, benches);
criterion_main!(core);
