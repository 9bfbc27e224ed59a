"""`cargo xtask bench python`: the raig Python package beside allantools in one process, and the
streaming filter's per-step cost from Python. Prints a Markdown table; exits non-zero when the
values disagree (1e-9 relative). Timings are printed, never asserted.

Usage: python python_bench.py --adis PATH_TO_session1.csv
"""
import argparse
import csv
import sys
import time

import allantools
import numpy as np

import raig


def best_of(repeat, fn):
    best = float("inf")
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--adis", required=True, help="the ADIS16405 static session CSV")
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()

    with open(a.adis, newline="") as f:
        reader = csv.reader(f)
        col = next(reader).index("gx_dps")
        y = np.array([float(row[col]) for row in reader])

    print(f"\n## raig from Python (`cargo xtask bench python`), raig {raig.__version__}, "
          f"allantools {allantools.__version__}\n")
    print("| what | samples / frames | allantools s | raig s | ratio | max rel. diff |")
    print("|---|---|---|---|---|---|")
    raig.allan(y[:1000], 100.0)  # warm the thread pool once, outside the timing
    worst_all = 0.0
    for label, taus in (("octave", "octave"), ("decade", "decade")):
        raig_s, (t, d, _, _) = best_of(a.repeat, lambda: raig.allan(y, 100.0, taus=taus))
        peer_s, (t2, d2, _, _) = best_of(
            a.repeat, lambda: allantools.oadev(y, rate=100.0, data_type="freq", taus=t))
        worst = float(np.max(np.abs(d - d2) / d2))
        worst_all = max(worst_all, worst)
        print(f"| oadev {label}, ADIS16405 gx | {len(y)} | {peer_s:.4f} | {raig_s:.4f} | "
              f"{peer_s / raig_s:.1f}x | {worst:.1e} |")

    rng = np.random.default_rng(1)
    for n, name in ((72, "hmm"), (72, "mean"), (72, "kalman-steady"), (8, "hmm")):
        frames = 60_000
        rates = 0.1 * rng.standard_normal((frames, n)) + 0.01 * rng.standard_normal(n)
        f = raig.Filter(n, rate_hz=100.0, filter=name, calibration_s=30.0)
        f.calibrate(rates[:3000])
        blocks = [rates[k:k + 1000] for k in range(0, frames, 1000)]
        t0 = time.perf_counter()
        for b in blocks:
            f.step_many(b)
        per_block = (time.perf_counter() - t0) / frames * 1e6
        g = raig.Filter(n, rate_hz=100.0, filter=name, calibration_s=30.0)
        g.calibrate(rates[:3000])
        t0 = time.perf_counter()
        for k in range(5000):
            g.step(rates[k])
        per_frame = (time.perf_counter() - t0) / 5000 * 1e6
        print(f"| `Filter.step_many` ({name}, n = {n}, blocks of 1000) | {frames} | | "
              f"{per_block:.2f} us/step | | |")
        print(f"| `Filter.step` ({name}, n = {n}, one frame per call) | 5000 | | "
              f"{per_frame:.2f} us/step | | |")
    if worst_all > 1e-9:
        print(f"values differ from allantools by {worst_all:.1e} relative (limit 1e-9)",
              file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
