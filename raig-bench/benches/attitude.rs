//! Criterion bench of one online frame of a 3-axis array with attitude (`cargo bench -p
//! raig-bench --bench attitude`): a rate filter per body axis on n = 1, 8 and 72 gyros, then
//! the `6d` attitude filter on the three fused rates and a specific force, the robot loop's
//! per-frame work (issue 43: median at most 10 us at n = 72).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use raig_core::config::{AttitudeConfig, BuildContext};
use raig_core::{Frame, InitialConditions, RateFilter};
use raig_filters::SixDConfig;

mod common;
use common::frames;

fn frame_with_attitude(c: &mut Criterion) {
    let dt = 0.01;
    let mut group = c.benchmark_group("frame, 3 axes + 6d");
    for filter_name in ["hmm", "hmm-still"] {
        for n in [1usize, 8, 72] {
            // Three axes' data: the bench frames, shifted per axis.
            let data: [Vec<Vec<f64>>; 3] = [frames(n, 4000), frames(n, 4001), frames(n, 4002)];
            let config = raig_fuse::registry::filter_config(filter_name).expect("registered");
            let mut filters: Vec<Box<dyn RateFilter>> = (0..3)
                .map(|_| {
                    let mut f = config.build(&BuildContext::new(n, dt)).expect("builds");
                    f.reset(&InitialConditions::zero_bias(n, 0.04, dt))
                        .expect("resets");
                    f
                })
                .collect();
            let mut attitude = SixDConfig::default().build(dt).expect("builds");
            attitude.reset([0.0, 0.0, 9.80665]);
            let mut k = 0usize;
            group.bench_function(BenchmarkId::new(filter_name, n), |b| {
                b.iter(|| {
                    k = (k + 1) % 4000;
                    let mut body = [0.0; 3];
                    for (axis, filter) in filters.iter_mut().enumerate() {
                        let frame = Frame {
                            time_s: k as f64 * dt,
                            rates_dps: &data[axis][k],
                            truth_rate_dps: None,
                            truth_heading_deg: None,
                            inputs: &[],
                        };
                        body[axis] = filter.step(&frame, dt).rate_dps;
                    }
                    std::hint::black_box(attitude.step(dt, body, [0.1, -0.2, 9.8], false))
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, frame_with_attitude);
criterion_main!(benches);
