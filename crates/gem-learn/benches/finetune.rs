//! Cost of GEM's phase-2 fine-tune (5000 updates of 16 regression states + 16 positives + 16
//! negatives, regression + ranking losses, clip 1.0, Adam) on dense and one-edge graphs of 3
//! and 4 objects, and of scoring query/test candidates.
//!
//! `cargo bench -p gem-learn --bench finetune -- --sample-size 10`
//!
//! Single-threaded benchmarks report the thread's CPU time (as the spec's stack measurements
//! do), so that other work on a shared machine distorts them less; the parallel scoring
//! benchmark reports wall time.

use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use gem_learn::graph::{Graph, Mappings};
use gem_learn::mappings::{mapped_edge_features, MappingConfig};
use gem_learn::nn::{
    Adam, AdamConfig, EdgeBatch, EdgeMlp, EdgeMlpConfig, FineTuneConfig, FineTuner, Gradients,
    Workspace,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const UPDATES: usize = 5000;
const STATES_PER_GROUP: usize = 16;
/// Distinct batches cycled through, so that the timing is the network's and not the cost of
/// generating (in GEM: mapping) fresh states.
const BATCH_POOL: usize = 32;

fn random_observations(rng: &mut ChaCha8Rng, states: usize, objects: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; states * objects * 13];
    for object in out.chunks_exact_mut(13) {
        object[0] = rng.gen_range(-15.0..15.0);
        object[1] = rng.gen_range(-15.0..15.0);
        object[2] = rng.gen_range(-std::f32::consts::PI..std::f32::consts::PI);
        object[3 + rng.gen_range(0..5)] = 1.0;
        object[8 + rng.gen_range(0..5)] = 1.0;
    }
    out
}

fn dense_pairs(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|i| (i + 1..n).flat_map(move |j| [(i, j), (j, i)]))
        .collect()
}

/// CPU time of the calling thread, from `/proc/thread-self/schedstat` (Linux); wall time where
/// that is unavailable.
struct ThreadCpuTime;

static WALL_TIME: WallTime = WallTime;

fn thread_cpu_time() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let nanos: u64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(nanos))
}

impl Measurement for ThreadCpuTime {
    type Intermediate = (Option<Duration>, std::time::Instant);
    type Value = Duration;

    fn start(&self) -> Self::Intermediate {
        (thread_cpu_time(), std::time::Instant::now())
    }
    fn end(&self, (cpu, wall): Self::Intermediate) -> Duration {
        match (cpu, thread_cpu_time()) {
            (Some(start), Some(end)) => end.saturating_sub(start),
            _ => wall.elapsed(),
        }
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        WALL_TIME.formatter()
    }
}

fn fine_tune(c: &mut Criterion<ThreadCpuTime>) {
    let mut group = c.benchmark_group("finetune_5000_updates");
    for objects in [3, 4] {
        for (graph, pairs) in [
            ("dense", dense_pairs(objects)),
            ("one_edge", vec![(0, 1), (1, 0)]),
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).expect("net");
            let pool: Vec<EdgeBatch<f32>> = (0..BATCH_POOL)
                .map(|_| {
                    let observations = random_observations(&mut rng, 3 * STATES_PER_GROUP, objects);
                    EdgeBatch::from_states(&observations, objects, &pairs)
                })
                .collect();
            let targets: Vec<f32> = (0..STATES_PER_GROUP)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect();
            let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
            let id = BenchmarkId::new(format!("{objects}_objects"), graph);
            group.bench_function(id, |b| {
                b.iter(|| {
                    for batch in pool.iter().cycle().take(UPDATES) {
                        tuner
                            .step(&mut net, batch, &targets, STATES_PER_GROUP)
                            .expect("finite training");
                    }
                })
            });
        }
    }
    group.finish();
}

/// The same 5000 updates as GEM runs them: every update draws its 48 states from real
/// scenario layouts and maps each with fresh rotation, scale and shift (every edge carries both
/// flags), so the figure includes building the mapped edge features.
fn fine_tune_with_mappings(c: &mut Criterion<ThreadCpuTime>) {
    let mut group = c.benchmark_group("finetune_5000_updates_with_mappings");
    for (task, objects) in [("task5", 3), ("task6", 4)] {
        let scenario = watchmove::task::builtin(task)
            .expect("built-in task")
            .scenario;
        let feasibility = scenario.feasibility();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let states: Vec<watchmove::State> = (0..256)
            .map(|_| {
                watchmove::sampler::uniform(&feasibility, &scenario.train, &mut rng)
                    .expect("feasible layout")
            })
            .collect();
        let both = Mappings {
            rotation: true,
            scale: true,
        };
        let mut dense = Graph::full(objects);
        let mut one_edge = Graph::from_edges(objects, [(0, 1)]).expect("edge");
        for (a, b) in dense.edges().collect::<Vec<_>>() {
            dense.set_mappings(a, b, both);
        }
        one_edge.set_mappings(0, 1, both);
        for (label, graph) in [("dense", dense), ("one_edge", one_edge)] {
            let mut net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).expect("net");
            let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
            let pairs = graph.num_ordered_pairs();
            let row = pairs * gem_learn::nn::EDGE_FEATURES;
            let mut batch = EdgeBatch::new(pairs);
            batch.features = vec![0.0; 3 * STATES_PER_GROUP * row];
            let targets: Vec<f32> = (0..STATES_PER_GROUP)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect();
            let config = MappingConfig::default();
            let id = BenchmarkId::new(format!("{objects}_objects"), label);
            group.bench_function(id, |b| {
                b.iter(|| {
                    for _ in 0..UPDATES {
                        for out in batch.features.chunks_exact_mut(row) {
                            let state = &states[rng.gen_range(0..states.len())];
                            mapped_edge_features(
                                state,
                                &scenario.objects,
                                &graph,
                                &config,
                                &mut rng,
                                out,
                            );
                        }
                        tuner
                            .step(&mut net, &batch, &targets, STATES_PER_GROUP)
                            .expect("finite training");
                    }
                })
            });
        }
    }
    group.finish();
}

/// One Adam step over the default network's 4 065 parameters, with every moment normal and with
/// a share of "dead" parameters (zero gradient, first moment decayed into the subnormals), as a
/// fine-tune of a few thousand updates leaves them.
fn adam_step(c: &mut Criterion<ThreadCpuTime>) {
    let mut group = c.benchmark_group("adam_step_4065_params");
    for dead_percent in [0u64, 11, 30] {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).expect("net");
        let mut adam = Adam::new(AdamConfig::with_lr(3e-4), &net);
        let mut grads = Gradients::zeros_like(&net);
        for g in grads.values_mut() {
            *g = rng.gen_range(-1e-2..1e-2);
        }
        // Warm the moments up on live gradients, then kill a share of the parameters.
        for _ in 0..20 {
            adam.step(&mut net, &grads).expect("finite");
        }
        for g in grads.values_mut() {
            if rng.gen_range(0..100) < dead_percent {
                *g = 0.0;
            }
        }
        // 700 steps of zero gradient take a first moment of about 1e-3 below 2^-126.
        for _ in 0..700 {
            adam.step(&mut net, &grads).expect("finite");
        }
        group.bench_function(BenchmarkId::new("dead_percent", dead_percent), |b| {
            b.iter(|| adam.step(&mut net, &grads).expect("finite"))
        });
    }
    group.finish();
}

fn scoring(c: &mut Criterion<ThreadCpuTime>) {
    let mut group = c.benchmark_group("score_4_objects_dense");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).expect("net");
    let pairs = dense_pairs(4);
    for states in [1000, 10_000] {
        let observations = random_observations(&mut rng, states, 4);
        let mut rewards = vec![0.0f32; states];
        let mut ws = Workspace::new();
        group.bench_function(BenchmarkId::new("serial", states), |b| {
            b.iter(|| net.score_states(&observations, 4, &pairs, &mut ws, &mut rewards))
        });
    }
    group.finish();
}

fn parallel_scoring(c: &mut Criterion) {
    let mut group = c.benchmark_group("score_4_objects_dense_parallel_wall");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).expect("net");
    let pairs = dense_pairs(4);
    let observations = random_observations(&mut rng, 10_000, 4);
    let mut rewards = vec![0.0f32; 10_000];
    group.bench_function("10000", |b| {
        b.iter(|| net.score_states_parallel(&observations, 4, &pairs, &mut rewards))
    });
    group.finish();
}

criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpuTime).sample_size(10);
    targets = fine_tune, fine_tune_with_mappings, adam_step, scoring
}
criterion_group! {
    name = wall_time;
    config = Criterion::default().sample_size(10);
    targets = parallel_scoring
}
criterion_main!(cpu_time, wall_time);
