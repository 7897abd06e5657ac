//! Criterion benchmark of layout prediction: |Z| = 4 on a 250x250 belief end to end (input
//! building, one batched ONNX Runtime call, post-processing) next to the bare ONNX Runtime call
//! on the same batch, with 1 and 2 intra-op threads. Needs a generator: COGNIPLAN_MODELS or
//! models/ (skipped with a message otherwise).

use cogniplan::map::Cell;
use cogniplan::predict::input::ModelInput;
use cogniplan::predict::{Generator, conditioning};
use cogniplan::sim::worlds::{WorldSpec, generate};
use cogniplan::sim::{LayoutKind, Lidar};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::PathBuf;

fn benches(c: &mut Criterion) {
    let dir = std::env::var_os("COGNIPLAN_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models")));
    let model = dir.join("generator.onnx");
    if !model.is_file() {
        eprintln!(
            "skipping the prediction benchmark: {} not found",
            model.display()
        );
        return;
    }
    let world = generate(&WorldSpec::new(LayoutKind::Room, 1_000_000)).expect("world");
    let mut belief = world.grid.like(Cell::Unknown);
    Lidar::default().scan(&world.grid, &mut belief, world.start);
    let zs = conditioning(4).expect("z");
    for threads in [1usize, 2] {
        let g = Generator::from_file(&model, threads).expect("model");
        let mut group = c.benchmark_group(format!("predict_z4_250x250_threads{threads}"));
        group.sample_size(20);
        group.bench_function("end_to_end", |b| {
            b.iter(|| black_box(g.predict(&belief, world.start, zs, 256).expect("predict")))
        });
        let inp = ModelInput::build(&belief, world.start, 256).expect("input");
        let n = zs.len();
        let (h, w) = (inp.height, inp.width);
        let bb: Vec<f32> = (0..n).flat_map(|_| inp.belief.iter().copied()).collect();
        let mm: Vec<f32> = (0..n).flat_map(|_| inp.mask.iter().copied()).collect();
        let z: Vec<f32> = zs.iter().flatten().copied().collect();
        group.bench_function("onnx_runtime_only", |b| {
            b.iter(|| {
                black_box(
                    g.run(n, h, w, bb.clone(), mm.clone(), z.clone())
                        .expect("run"),
                )
            })
        });
        group.finish();
    }
}

criterion_group!(predict, benches);
criterion_main!(predict);
