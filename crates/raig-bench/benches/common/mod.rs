//! Shared bench input: deterministic frames of `n` gyros (pseudo-noise of 0.12 deg/s peak to
//! peak) alternating between still and 20 deg/s every 200 frames.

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
