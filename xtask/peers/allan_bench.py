"""allantools side of `cargo xtask bench allan`: makes the shared data set, times
allantools.oadev on it, and writes its values for the comparison.

Data: white rate noise plus a rate random walk, float64 little-endian, written raw so raig reads
exactly the same numbers.
"""
import argparse
import json
import time

import allantools
import numpy as np


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--samples", type=int, required=True)
    p.add_argument("--rate-hz", type=float, default=100.0)
    p.add_argument("--factors-file", required=True, help="file of comma-separated averaging factors m")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--data", required=True, help="where to write the raw float64 data")
    p.add_argument("--out", required=True, help="where to write the JSON result")
    a = p.parse_args()

    rng = np.random.default_rng(a.seed)
    white = 0.04 * rng.standard_normal(a.samples)
    walk = np.cumsum(2e-5 * rng.standard_normal(a.samples))
    y = (white + walk + 0.3).astype("<f8")
    y.tofile(a.data)

    with open(a.factors_file) as f:
        m = np.array([int(v) for v in f.read().split(",")], dtype=float)
    taus = m / a.rate_hz
    best = float("inf")
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        taus_used, dev, _err, ns = allantools.oadev(y, rate=a.rate_hz, data_type="freq", taus=taus)
        best = min(best, time.perf_counter() - t0)
    used_m = np.round(np.asarray(taus_used) * a.rate_hz).astype(int)
    with open(a.out, "w") as f:
        json.dump(
            {
                "peer": "allantools " + allantools.__version__,
                "seconds": best,
                "m": used_m.tolist(),
                "oadev": np.asarray(dev).tolist(),
                "n_terms": np.asarray(ns).astype(int).tolist(),
            },
            f,
        )


if __name__ == "__main__":
    main()
