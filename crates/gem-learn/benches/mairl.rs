//! Cost of M-AIRL (phase 1) per generator step, end to end: 20 rounds (5 120 generator steps,
//! 80 discriminator updates) on built-in tasks, with and without the successor cache.
//!
//! `cargo bench -p gem-learn --bench mairl`
//!
//! A short run is dominated by the first levels of the episode tree, which the cache serves
//! well; the full 500 000-step budget is timed by `gem bench` (`mairl_phase_s`).

use std::ops::ControlFlow;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use gem_learn::mairl::{train, MairlConfig};
use gem_learn::seed::Seeds;

const STEPS: usize = 20 * 256;

fn mairl_rounds(c: &mut Criterion) {
    let mut group = c.benchmark_group("mairl_5120_steps");
    for name in ["task1", "task5"] {
        let task = watchmove::task::builtin(name).expect("built-in task");
        let scenario = task.scenario;
        let demo = scenario.demonstration(0).expect("planned demo");
        for (label, cache_nodes) in [
            ("cached", MairlConfig::default().cache_nodes),
            ("uncached", 0),
        ] {
            let config = MairlConfig {
                cache_nodes,
                ..MairlConfig::with_steps(STEPS)
            };
            group.bench_function(BenchmarkId::new(name, label), |b| {
                b.iter(|| {
                    train(
                        &scenario.objects,
                        scenario.world,
                        &demo,
                        &config,
                        &Seeds::new(0),
                        &mut |_| ControlFlow::Continue(()),
                    )
                    .expect("training runs")
                })
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = mairl_rounds
}
criterion_main!(benches);
