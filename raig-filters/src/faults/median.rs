//! The consensus the residual test compares with: the median of the bias-corrected readings,
//! found by a selection on order-preserving integer keys (no allocation, no sort).

/// The integer whose order is `f64::total_cmp`'s (the map is its own inverse): a selection
/// compares integers, not floats.
#[inline(always)]
pub(super) fn order_key(bits: i64) -> i64 {
    bits ^ ((((bits >> 63) as u64) >> 1) as i64)
}

/// Median of `z_i - b_i` over the gyros `keep` accepts (NaN when none); `scratch` holds at
/// least `rates.len()` keys.
pub(super) fn median(
    scratch: &mut [i64],
    rates: &[f64],
    biases: &[f64],
    keep: impl Fn(usize) -> bool,
) -> f64 {
    let (mut m, mut sum) = (0, 0.0);
    for (i, (z, b)) in rates.iter().zip(biases).enumerate() {
        let c = z - b;
        if keep(i) && c.is_finite() {
            scratch[m] = order_key(c.to_bits() as i64);
            sum += c;
            m += 1;
        }
    }
    select_median(&mut scratch[..m], sum / m as f64)
}

/// How many order statistics next to a guess [`select_median`] gathers in one pass.
pub(super) const NEAR_GUESS: usize = 8;

/// The `N` keys nearest `pivot` on one side, nearest first: with `ABOVE`, the smallest at or
/// above it (`i64::MAX` where fewer), else the largest below it (`i64::MIN` where fewer). A
/// compare-exchange chain per key, without branches: for the few ranks [`select_median`] needs
/// next to its guess, cheaper than a sorted insertion whose branches a random order defeats.
#[inline(always)]
pub(super) fn nearest<const N: usize, const ABOVE: bool>(keys: &[i64], pivot: i64) -> [i64; N] {
    let empty = if ABOVE { i64::MAX } else { i64::MIN };
    let mut buf = [empty; N];
    for &k in keys {
        let mut x = if (k >= pivot) == ABOVE { k } else { empty };
        for slot in buf.iter_mut() {
            let (near, far) = if ABOVE {
                ((*slot).min(x), (*slot).max(x))
            } else {
                ((*slot).max(x), (*slot).min(x))
            };
            *slot = near;
            x = far;
        }
    }
    buf
}

/// The `need` (1 to [`NEAR_GUESS`]) keys nearest `pivot` on one side, nearest first, as
/// [`nearest`] gives them, in a [`NEAR_GUESS`]-long buffer: up to 4 by its chain, more by a
/// sorted insertion (one branch per key, rarely taken once the buffer is full).
pub(super) fn near_ranks<const ABOVE: bool>(
    keys: &[i64],
    pivot: i64,
    need: usize,
) -> [i64; NEAR_GUESS] {
    let empty = if ABOVE { i64::MAX } else { i64::MIN };
    let mut out = [empty; NEAR_GUESS];
    let mut put = |a: &[i64]| out[..a.len()].copy_from_slice(a);
    match need {
        1 => put(&nearest::<1, ABOVE>(keys, pivot)),
        2 => put(&nearest::<2, ABOVE>(keys, pivot)),
        3 => put(&nearest::<3, ABOVE>(keys, pivot)),
        4 => put(&nearest::<4, ABOVE>(keys, pivot)),
        _ => {
            // `nearer(a, b)`: `a` lies nearer the pivot than `b` on this side.
            let nearer = |a: i64, b: i64| if ABOVE { a < b } else { a > b };
            for &k in keys {
                // `&`, not `&&`: which side of the pivot a key lies is a coin flip.
                if ((k >= pivot) == ABOVE) & nearer(k, out[need - 1]) {
                    let mut j = need - 1;
                    while j > 0 && nearer(k, out[j - 1]) {
                        out[j] = out[j - 1];
                        j -= 1;
                    }
                    out[j] = k;
                }
            }
        }
    }
    out
}

/// The median of the values whose [`order_key`]s `keys` holds (NaN for none); reorders `keys`.
///
/// `guess` (the values' mean, which lies within a few ranks of the median of noisy readings)
/// speeds it up: one pass counts the keys below it; when the guess lies between the two middle
/// values (an even count), a second pass takes the largest key below it and the smallest above;
/// when the median's ranks lie within [`NEAR_GUESS`] on one side of it, a second pass gathers
/// them in a small sorted buffer (a branch-free chain, [`nearest`], for up to 4). When the guess
/// is far off (or NaN, or there are fewer than 3 values), fewer than `2 NEAR_GUESS` values have
/// each key's rank counted, and more run a selection. The value is the same either way.
pub(super) fn select_median(keys: &mut [i64], guess: f64) -> f64 {
    let m = keys.len();
    if m == 0 {
        return f64::NAN;
    }
    let value = |key: i64| f64::from_bits(order_key(key) as u64);
    let middle = |low: i64, high: i64| {
        if m % 2 == 1 {
            value(high)
        } else {
            0.5 * (value(low) + value(high))
        }
    };
    // The ranks wanted: `first..=last` (one rank for odd m, two for even).
    let last = m / 2;
    let first = if m % 2 == 1 { last } else { last - 1 };
    if m >= 3 && guess.is_finite() {
        let pivot = order_key(guess.to_bits() as i64);
        let below = keys.iter().filter(|&&k| k < pivot).count();
        if first < below && below <= last {
            // The guess lies between the two middle values (m even; the usual case): they are
            // the largest key below it and the smallest at or above it (selects, not
            // branches: which side a key lies is a coin flip).
            let (mut low, mut high) = (i64::MIN, i64::MAX);
            for &k in keys.iter() {
                let is_below = k < pivot;
                low = low.max(if is_below { k } else { i64::MIN });
                high = high.min(if is_below { i64::MAX } else { k });
            }
            return middle(low, high);
        }
        if first >= below && last < below + NEAR_GUESS {
            // The smallest `need` keys at or above the pivot hold ranks below..below + need.
            let buf = near_ranks::<true>(keys, pivot, last - below + 1);
            return middle(buf[first - below], buf[last - below]);
        }
        if last < below && first + NEAR_GUESS >= below {
            // The largest `need` keys below the pivot, largest first, hold ranks
            // below - 1 down to below - need.
            let buf = near_ranks::<false>(keys, pivot, below - first);
            return middle(buf[below - 1 - first], buf[below - 1 - last]);
        }
    }
    if m < 2 * NEAR_GUESS {
        // Few values (a 10-gyro array): each key's rank counted against all the others (ties
        // ranked by position, so the ranks are a permutation), without branches: cheaper than
        // a selection's mispredicted partitions at this size.
        let (mut low, mut high) = (0i64, 0i64);
        for (i, &key) in keys.iter().enumerate() {
            let mut rank = 0usize;
            for (j, &other) in keys.iter().enumerate() {
                rank += usize::from((other < key) | ((other == key) & (j < i)));
            }
            low = if rank == first { key } else { low };
            high = if rank == last { key } else { high };
        }
        return middle(low, high);
    }
    let (lower_half, upper, _) = keys.select_nth_unstable(last);
    let upper = *upper;
    let lower = if m % 2 == 1 {
        upper
    } else {
        lower_half.iter().copied().max().unwrap_or(upper)
    };
    middle(lower, upper)
}
