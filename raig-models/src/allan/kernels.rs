//! The Allan kernels' inner loops: the second- and third-difference sums (pulp-dispatched
//! SIMD, AVX-512, AVX2+FMA or SSE2 at run time, fixed accumulation order), the column and
//! sweep sums of the averaging factors, and the chunked angle sum with its finiteness check.

use rayon::prelude::*;

/// `sum (a - 2b + c)^2` over equal-length slices (the overlapping Allan sum), compiled for the
/// best instruction set of the CPU at run time (pulp dispatch: AVX-512, AVX2+FMA or SSE2).
/// Four vector accumulators in a fixed order: the same result on every run of one machine.
pub(super) fn sum_sq_second_diff(a: &[f64], b: &[f64], c: &[f64]) -> f64 {
    pulp::Arch::new().dispatch(SecondDiff { a, b, c })
}

/// `sum (a - 3b + 3c - d)^2` (the overlapping Hadamard sum), dispatched the same way.
pub(super) fn sum_sq_third_diff(a: &[f64], b: &[f64], c: &[f64], d: &[f64]) -> f64 {
    pulp::Arch::new().dispatch(ThirdDiff { a, b, c, d })
}

pub(super) struct SecondDiff<'a> {
    a: &'a [f64],
    b: &'a [f64],
    c: &'a [f64],
}

impl pulp::WithSimd for SecondDiff<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> f64 {
        second_diff_simd(simd, self.a, self.b, self.c)
    }
}

/// The body of [`sum_sq_second_diff`] for one instruction set.
#[inline(always)]
pub(super) fn second_diff_simd<S: pulp::Simd>(simd: S, a: &[f64], b: &[f64], c: &[f64]) -> f64 {
    {
        let (a, a_tail) = S::as_simd_f64s(a);
        let (b, b_tail) = S::as_simd_f64s(b);
        let (c, c_tail) = S::as_simd_f64s(c);
        let minus_two = simd.splat_f64s(-2.0);
        let zero = simd.splat_f64s(0.0);
        let mut acc = [zero; 4];
        let blocks = a.len() / 4;
        for k in 0..blocks {
            for (l, acc_l) in acc.iter_mut().enumerate() {
                let i = 4 * k + l;
                let d = simd.mul_add_f64s(minus_two, b[i], simd.add_f64s(a[i], c[i]));
                *acc_l = simd.mul_add_f64s(d, d, *acc_l);
            }
        }
        for i in 4 * blocks..a.len() {
            let d = simd.mul_add_f64s(minus_two, b[i], simd.add_f64s(a[i], c[i]));
            acc[0] = simd.mul_add_f64s(d, d, acc[0]);
        }
        let total = simd.add_f64s(simd.add_f64s(acc[0], acc[1]), simd.add_f64s(acc[2], acc[3]));
        let mut s = simd.reduce_sum_f64s(total);
        for ((x, y), z) in a_tail.iter().zip(b_tail).zip(c_tail) {
            let d = x - 2.0 * y + z;
            s += d * d;
        }
        s
    }
}

/// Overlapping Allan sums `sum_i (x[i+2m] - 2 x[i+m] + x[i])^2` for ascending, distinct
/// factors `m`, in one cache-blocked sweep instead of one pass over the record per factor.
///
/// The record is cut into spans of [`SWEEP_SPAN`] starting points and the factors into groups
/// of [`SWEEP_GROUP`]; each (span, group) is one parallel work item. Inside an item, blocks of
/// [`SWEEP_BLOCK`] starting points are taken one at a time and every factor of the group is
/// summed over the block before the next block: the block's own angles stay in L1 for all
/// factors, and for neighbouring factors so do the shifted windows (consecutive factors
/// overlap, and an octave's `2m` window is the next factor's `m` window). A 9-million-sample
/// record at octave factors then reads memory a few times instead of 23 times. Partial sums are
/// combined in span order, so the result does not depend on the thread count.
///
/// Factors that are multiples of [`COLUMN_PERIOD`] (the long taus of an octave or decade set)
/// go instead through [`column_sums`], which reads the record from memory once for all of them.
pub(crate) fn oadev_sums(x: &[f64], factors: &[usize]) -> Vec<f64> {
    debug_assert!(factors.windows(2).all(|w| w[0] < w[1]));
    let (far, near): (Vec<usize>, Vec<usize>) =
        factors.iter().partition(|&&m| m % COLUMN_PERIOD == 0);
    let mut far_sums = column_sums(x, &far).into_iter();
    let mut near_sums = sweep_sums(x, &near).into_iter();
    factors
        .iter()
        .map(|&m| {
            let next = if m % COLUMN_PERIOD == 0 {
                far_sums.next()
            } else {
                near_sums.next()
            };
            next.expect("one sum per factor")
        })
        .collect()
}

/// The period of [`column_sums`]: 65536 angles (512 KiB).
pub(super) const COLUMN_PERIOD: usize = 1 << 16;
/// Starting points per column block (4 KiB of angles).
pub(super) const COLUMN_BLOCK: usize = 512;

/// Overlapping Allan sums for factors that are multiples of [`COLUMN_PERIOD`] `P`.
///
/// A term at start `i` reads the angles at `i`, `i + m` and `i + 2m`, which all lie in the
/// same residue class modulo `P`. So the record is taken as `P / B` columns, column `r` being
/// the blocks of `B` angles starting at `r + kP`, k = 0, 1, ...: every term of these factors
/// starting in a block of the column reads only blocks of that column. A column of a
/// 9-million-sample record is about 140 blocks of 4 KiB, held in L2 while every factor is summed
/// over it, so each angle comes from memory once for all long taus (a sweep per tau would read
/// the 72 MB record once per tau, with three streams far apart). Columns are the parallel work
/// items, combined in column order.
pub(super) fn column_sums(x: &[f64], factors: &[usize]) -> Vec<f64> {
    if factors.is_empty() {
        return Vec::new();
    }
    let partials: Vec<Vec<f64>> = (0..COLUMN_PERIOD / COLUMN_BLOCK)
        .into_par_iter()
        .map(|column| {
            let mut sums = vec![0.0; factors.len()];
            pulp::Arch::new().dispatch(BlockWalk {
                x,
                factors,
                first: column * COLUMN_BLOCK,
                block: COLUMN_BLOCK,
                stride: COLUMN_PERIOD,
                end: x.len(),
                sums: &mut sums,
            });
            sums
        })
        .collect();
    let mut sums = vec![0.0; factors.len()];
    for partial in &partials {
        for (total, p) in sums.iter_mut().zip(partial) {
            *total += p;
        }
    }
    sums
}

/// [`oadev_sums`] for any ascending, distinct factors, by spans and blocks.
pub(super) fn sweep_sums(x: &[f64], factors: &[usize]) -> Vec<f64> {
    let n_terms = |m: usize| x.len().saturating_sub(2 * m);
    let max_terms = factors.iter().map(|&m| n_terms(m)).max().unwrap_or(0);
    let groups: Vec<&[usize]> = factors.chunks(SWEEP_GROUP).collect();
    let items: Vec<(usize, usize)> = (0..max_terms.div_ceil(SWEEP_SPAN))
        .flat_map(|span| (0..groups.len()).map(move |group| (span, group)))
        .filter(|&(span, group)| n_terms(groups[group][0]) > span * SWEEP_SPAN)
        .collect();
    let partials: Vec<Vec<f64>> = items
        .par_iter()
        .map(|&(span, group)| {
            let mut sums = vec![0.0; groups[group].len()];
            pulp::Arch::new().dispatch(BlockWalk {
                x,
                factors: groups[group],
                first: span * SWEEP_SPAN,
                block: SWEEP_BLOCK,
                stride: SWEEP_BLOCK,
                end: (span + 1) * SWEEP_SPAN,
                sums: &mut sums,
            });
            sums
        })
        .collect();
    let mut sums = vec![0.0; factors.len()];
    for (&(_, group), partial) in items.iter().zip(&partials) {
        for (total, p) in sums[group * SWEEP_GROUP..].iter_mut().zip(partial) {
            *total += p;
        }
    }
    sums
}

/// Starting points per parallel work item of [`oadev_sums`].
pub(super) const SWEEP_SPAN: usize = 1 << 16;
/// Starting points per cache block (8 KiB of angles).
pub(super) const SWEEP_BLOCK: usize = 1024;
/// Factors per work item.
pub(super) const SWEEP_GROUP: usize = 128;

/// One work item of [`sweep_sums`] or [`column_sums`]: blocks of `block` starting points at
/// `first`, `first + stride`, ... below `end`, every factor summed over a block before the next.
pub(super) struct BlockWalk<'a> {
    x: &'a [f64],
    factors: &'a [usize],
    first: usize,
    block: usize,
    stride: usize,
    end: usize,
    sums: &'a mut [f64],
}

impl pulp::WithSimd for BlockWalk<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let mut i0 = self.first;
        while i0 < self.end {
            let i1 = (i0 + self.block).min(self.end);
            block_sums(simd, self.x, self.factors, i0, i1, self.sums);
            i0 += self.stride;
        }
    }
}

/// Adds to `sums[k]` the overlapping Allan terms of `factors[k]` (ascending) that start in
/// `i0..i1`. A factor followed by its double (an octave) shares a pass with it: the pair reads
/// the angles at `i`, `i + m`, `i + 2m` and `i + 4m`, four loads for two terms instead of six.
#[inline(always)]
pub(super) fn block_sums<S: pulp::Simd>(
    simd: S,
    x: &[f64],
    factors: &[usize],
    i0: usize,
    i1: usize,
    sums: &mut [f64],
) {
    let last = |m: usize| i1.min(x.len().saturating_sub(2 * m));
    let mut k = 0;
    while k < factors.len() {
        let m = factors[k];
        let last_m = last(m);
        // Factors ascend, so their term counts descend: once a factor has no terms in this
        // block, none of the larger ones has.
        if last_m <= i0 {
            break;
        }
        if k + 1 < factors.len() && factors[k + 1] == 2 * m && last(2 * m) > i0 {
            let last_2m = last(2 * m);
            let (a, b) = second_diff_pair_simd(
                simd,
                &x[i0..last_2m],
                &x[i0 + m..last_2m + m],
                &x[i0 + 2 * m..last_2m + 2 * m],
                &x[i0 + 4 * m..last_2m + 4 * m],
            );
            sums[k] += a;
            sums[k + 1] += b;
            if last_m > last_2m {
                sums[k] += second_diff_simd(
                    simd,
                    &x[last_2m + 2 * m..last_m + 2 * m],
                    &x[last_2m + m..last_m + m],
                    &x[last_2m..last_m],
                );
            }
            k += 2;
        } else {
            sums[k] += second_diff_simd(
                simd,
                &x[i0 + 2 * m..last_m + 2 * m],
                &x[i0 + m..last_m + m],
                &x[i0..last_m],
            );
            k += 1;
        }
    }
}

/// `(sum (x2 - 2 x1 + x0)^2, sum (x4 - 2 x2 + x0)^2)` over equal-length slices: the
/// overlapping Allan sums of a factor and its double.
#[inline(always)]
pub(super) fn second_diff_pair_simd<S: pulp::Simd>(
    simd: S,
    x0: &[f64],
    x1: &[f64],
    x2: &[f64],
    x4: &[f64],
) -> (f64, f64) {
    let (v0, t0) = S::as_simd_f64s(x0);
    let (v1, t1) = S::as_simd_f64s(x1);
    let (v2, t2) = S::as_simd_f64s(x2);
    let (v4, t4) = S::as_simd_f64s(x4);
    let minus_two = simd.splat_f64s(-2.0);
    let zero = simd.splat_f64s(0.0);
    // Two accumulators per sum in named variables (indexing an array by `i % 2` would keep
    // them in memory), so the multiply-adds of consecutive vectors overlap.
    let (mut a0, mut a1, mut b0, mut b1) = (zero, zero, zero, zero);
    let pairs = v0.len() / 2;
    for i in 0..pairs {
        let (j, k) = (2 * i, 2 * i + 1);
        let d = simd.mul_add_f64s(minus_two, v1[j], simd.add_f64s(v2[j], v0[j]));
        a0 = simd.mul_add_f64s(d, d, a0);
        let d = simd.mul_add_f64s(minus_two, v2[j], simd.add_f64s(v4[j], v0[j]));
        b0 = simd.mul_add_f64s(d, d, b0);
        let d = simd.mul_add_f64s(minus_two, v1[k], simd.add_f64s(v2[k], v0[k]));
        a1 = simd.mul_add_f64s(d, d, a1);
        let d = simd.mul_add_f64s(minus_two, v2[k], simd.add_f64s(v4[k], v0[k]));
        b1 = simd.mul_add_f64s(d, d, b1);
    }
    if v0.len() % 2 == 1 {
        let j = v0.len() - 1;
        let d = simd.mul_add_f64s(minus_two, v1[j], simd.add_f64s(v2[j], v0[j]));
        a0 = simd.mul_add_f64s(d, d, a0);
        let d = simd.mul_add_f64s(minus_two, v2[j], simd.add_f64s(v4[j], v0[j]));
        b0 = simd.mul_add_f64s(d, d, b0);
    }
    let mut a = simd.reduce_sum_f64s(simd.add_f64s(a0, a1));
    let mut b = simd.reduce_sum_f64s(simd.add_f64s(b0, b1));
    for (((w, y1), y2), y4) in t0.iter().zip(t1).zip(t2).zip(t4) {
        let d_a = y2 - 2.0 * y1 + w;
        let d_b = y4 - 2.0 * y2 + w;
        a += d_a * d_a;
        b += d_b * d_b;
    }
    (a, b)
}

pub(super) struct ThirdDiff<'a> {
    a: &'a [f64],
    b: &'a [f64],
    c: &'a [f64],
    d: &'a [f64],
}

impl pulp::WithSimd for ThirdDiff<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> f64 {
        let (a, a_tail) = S::as_simd_f64s(self.a);
        let (b, b_tail) = S::as_simd_f64s(self.b);
        let (c, c_tail) = S::as_simd_f64s(self.c);
        let (d, d_tail) = S::as_simd_f64s(self.d);
        let three = simd.splat_f64s(3.0);
        let (mut acc0, mut acc1) = (simd.splat_f64s(0.0), simd.splat_f64s(0.0));
        let h = |i: usize| {
            // a - 3b + 3c - d = (a - d) + 3 (c - b)
            simd.mul_add_f64s(three, simd.sub_f64s(c[i], b[i]), simd.sub_f64s(a[i], d[i]))
        };
        for i in 0..a.len() / 2 {
            let (h0, h1) = (h(2 * i), h(2 * i + 1));
            acc0 = simd.mul_add_f64s(h0, h0, acc0);
            acc1 = simd.mul_add_f64s(h1, h1, acc1);
        }
        if a.len() % 2 == 1 {
            let h0 = h(a.len() - 1);
            acc0 = simd.mul_add_f64s(h0, h0, acc0);
        }
        let mut s = simd.reduce_sum_f64s(simd.add_f64s(acc0, acc1));
        for (((w, x), y), z) in a_tail.iter().zip(b_tail).zip(c_tail).zip(d_tail) {
            let h = (w - z) + 3.0 * (y - x);
            s += h * h;
        }
        s
    }
}

/// Rates per chunk when angles are formed ([`Phase::from_rates_vec`]).
pub const ANGLE_CHUNK: usize = 1 << 16;

/// The sum of `values` in eight vector lanes (a fixed order), NaN when any value is not
/// finite (the sum of `v * 0` is 0 for finite values and NaN otherwise).
pub(super) struct SumWithFiniteCheck<'a> {
    pub(super) values: &'a [f64],
}

impl pulp::WithSimd for SumWithFiniteCheck<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> f64 {
        let (head, tail) = S::as_simd_f64s(self.values);
        let zero = simd.splat_f64s(0.0);
        let mut sums = [zero; 4];
        let mut probes = [zero; 4];
        let mut blocks = head.chunks_exact(4);
        for block in blocks.by_ref() {
            for l in 0..4 {
                sums[l] = simd.add_f64s(sums[l], block[l]);
                probes[l] = simd.mul_add_f64s(block[l], zero, probes[l]);
            }
        }
        for v in blocks.remainder() {
            sums[0] = simd.add_f64s(sums[0], *v);
            probes[0] = simd.mul_add_f64s(*v, zero, probes[0]);
        }
        let sum = simd.add_f64s(
            simd.add_f64s(sums[0], sums[1]),
            simd.add_f64s(sums[2], sums[3]),
        );
        let probe = simd.add_f64s(
            simd.add_f64s(probes[0], probes[1]),
            simd.add_f64s(probes[2], probes[3]),
        );
        let mut total = simd.reduce_sum_f64s(sum) + simd.reduce_sum_f64s(probe);
        for v in tail {
            total += v + v * 0.0;
        }
        total
    }
}
