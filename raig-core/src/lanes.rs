//! Hand-rolled SIMD: `N` independent accumulators over the whole chunks of `N` values (a
//! single running sum is one chain of dependent additions, which the compiler may not reorder;
//! `N` lanes vectorise), combined in a fixed order so that a result is the same on every
//! machine. The one home of raig's lane loops: the forward kernel's sums and dot products
//! (four lanes), the structured Kalman recursion's dot products (eight) and a recording's
//! largest reading.

/// Fold the whole chunks of `N` of `values` into `N` accumulators, each starting at `init`
/// (`acc[l] = f(acc[l], chunk[l])`); returns them and the tail (the last `len % N` values),
/// which the caller folds as it needs.
#[inline(always)]
pub fn fold<const N: usize>(
    values: &[f64],
    init: f64,
    mut f: impl FnMut(f64, f64) -> f64,
) -> ([f64; N], &[f64]) {
    let mut acc = [init; N];
    let chunks = values.chunks_exact(N);
    let tail = chunks.remainder();
    for chunk in chunks {
        for l in 0..N {
            acc[l] = f(acc[l], chunk[l]);
        }
    }
    (acc, tail)
}

/// The products `a[i] * b[i]` of the whole chunks of `N` summed into `N` lanes, and the tail's
/// dot product (summed in order); `b` is read as far as `a` reaches.
#[inline(always)]
fn dot_lanes<const N: usize>(a: &[f64], b: &[f64]) -> ([f64; N], f64) {
    let mut acc = [0.0f64; N];
    let full = a.len() / N * N;
    for (x, y) in a[..full].chunks_exact(N).zip(b[..full].chunks_exact(N)) {
        for l in 0..N {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f64 = a[full..].iter().zip(&b[full..]).map(|(x, y)| x * y).sum();
    (acc, tail)
}

/// `sum a[i] b[i]` in four lanes, combined pairwise: `((l0 + l1) + (l2 + l3)) + tail`.
#[inline]
pub fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let (acc, tail) = dot_lanes::<4>(a, b);
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `sum a[i] b[i]` in eight lanes, combined in lane order, then the tail.
#[inline]
pub fn dot8(a: &[f64], b: &[f64]) -> f64 {
    let (acc, tail) = dot_lanes::<8>(a, b);
    acc.iter().sum::<f64>() + tail
}

/// `sum values[i]` in four lanes, combined pairwise: `((l0 + l1) + (l2 + l3)) + tail`.
#[inline]
pub fn sum4(values: &[f64]) -> f64 {
    let (acc, tail) = fold::<4>(values, 0.0, |a, v| a + v);
    let tail: f64 = tail.iter().sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The products summed in the order the lanes and the combination prescribe, written out
    /// without the chunked loop.
    fn reference(a: &[f64], b: &[f64], lanes: usize, pairwise: bool) -> f64 {
        let full = a.len() / lanes * lanes;
        let mut acc = vec![0.0f64; lanes];
        for i in 0..full {
            acc[i % lanes] += a[i] * b[i];
        }
        let mut tail = -0.0f64;
        for i in full..a.len() {
            tail += a[i] * b[i];
        }
        let lanes_total = if pairwise {
            (acc[0] + acc[1]) + (acc[2] + acc[3])
        } else {
            acc.iter().fold(-0.0, |s, x| s + x)
        };
        lanes_total + tail
    }

    proptest! {
        #[test]
        fn the_lane_loops_sum_in_the_documented_order(
            pairs in proptest::collection::vec((-1e3f64..1e3, -1e3f64..1e3), 0..40)
        ) {
            let (a, b): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
            prop_assert_eq!(dot4(&a, &b).to_bits(), reference(&a, &b, 4, true).to_bits());
            prop_assert_eq!(dot8(&a, &b).to_bits(), reference(&a, &b, 8, false).to_bits());
            let ones = vec![1.0; a.len()];
            prop_assert_eq!(sum4(&a).to_bits(), reference(&a, &ones, 4, true).to_bits());
        }
    }

    #[test]
    fn fold_leaves_the_tail_to_the_caller() {
        let v = [1.0, -5.0, 3.0, 2.0, 9.0, -7.0];
        let (acc, tail) = fold::<4>(&v, f64::NEG_INFINITY, f64::max);
        assert_eq!(acc, [1.0, -5.0, 3.0, 2.0]);
        assert_eq!(tail, &[9.0, -7.0]);
    }
}
