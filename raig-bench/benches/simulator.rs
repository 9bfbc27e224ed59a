//! Criterion bench of the simulator's budget: one hour of 72 gyros at 1 kHz (259 million raw
//! samples) on one core must take at most 3 s (`cargo bench -p raig-bench --bench simulator`).

use criterion::{Criterion, criterion_group, criterion_main};
use raig_core::Seconds;
use raig_sim::{Chunk, SimConfig, Simulator};

fn one_hour_of_72_gyros(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let mut group = c.benchmark_group("simulator");
    group.sample_size(10);
    group.bench_function("paper-static 1 h, 72 gyros, 1 kHz, 1 thread", |b| {
        b.iter(|| {
            pool.install(|| {
                let mut config = SimConfig::preset("paper-static").expect("preset");
                config.duration = Seconds(3600.0);
                let mut sim = Simulator::new(config).expect("valid config");
                let mut chunk = Chunk::default();
                let mut checksum = 0.0;
                while sim.next_chunk(20_000, &mut chunk) > 0 {
                    checksum += chunk.rates_dps[0];
                }
                std::hint::black_box(checksum)
            })
        })
    });
    group.finish();
}

criterion_group!(benches, one_hour_of_72_gyros);
criterion_main!(benches);
