//! Shared bench input: deterministic frames of `n` gyros (pseudo-noise of 0.12 deg/s peak to
//! peak) alternating between still and 20 deg/s every 200 frames, and a servo-like truth to
//! train the learned model on.

/// A deterministic uniform [0, 1) sequence (a 64-bit LCG) for bench inputs.
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `steps` frames of `n` readings, deg/s.
pub fn frames(n: usize, steps: usize) -> Vec<Vec<f64>> {
    let mut next = uniform(5);
    (0..steps)
        .map(|k| {
            (0..n)
                .map(|_| {
                    let u = next() - 0.5;
                    let rate = if (k / 200) % 2 == 0 { 0.0 } else { 20.0 };
                    rate + 0.12 * u
                })
                .collect()
        })
        .collect()
}

/// A servo-like truth: dwell, accelerate to a random rate, decelerate, repeat (100 Hz).
#[allow(dead_code)] // used by the hmm and smooth benches, not by every bench that shares this module
pub fn servo_truth(seconds: f64) -> Vec<f64> {
    let mut uniform = uniform(17);
    let dt = 0.01;
    let mut truth = Vec::new();
    while (truth.len() as f64) * dt < seconds {
        let dwell = (100.0 + 400.0 * uniform()) as usize;
        truth.extend(std::iter::repeat_n(0.0, dwell));
        let target = (20.0 + 80.0 * uniform()) * if uniform() < 0.5 { -1.0 } else { 1.0 };
        let ramp = 150;
        for k in 0..ramp {
            truth.push(target * k as f64 / ramp as f64);
        }
        truth.extend(std::iter::repeat_n(target, 100));
        for k in 0..10 {
            truth.push(target * (10 - k) as f64 / 10.0);
        }
    }
    truth
}
