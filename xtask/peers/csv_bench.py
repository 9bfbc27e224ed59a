"""pandas side of `cargo xtask bench csv`: writes the shared two-column CSV once (seeded: a
time column at 100 Hz and one gyro of white noise, 183 MB at 9 million rows), times
`pandas.read_csv` on it and writes its column sums for the comparison."""
import argparse
import json
import os
import time

import numpy as np
import pandas as pd


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rows", type=int, required=True)
    p.add_argument("--file", required=True, help="the CSV (written when missing)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", required=True, help="where to write the JSON result")
    a = p.parse_args()

    if not os.path.exists(a.file):
        rng = np.random.default_rng(1)
        t = np.arange(a.rows) * 0.01
        g = 0.3 * rng.standard_normal(a.rows)
        frame = pd.DataFrame({"t_s": t, "gz_dps": g})
        partial = a.file + ".partial"
        frame.to_csv(partial, index=False, float_format="%.6f")
        os.replace(partial, a.file)

    best = float("inf")
    frame = None
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        frame = pd.read_csv(a.file)
        best = min(best, time.perf_counter() - t0)
    with open(a.out, "w") as f:
        json.dump(
            {
                "peer": "pandas " + pd.__version__,
                "seconds": best,
                "rows": int(len(frame)),
                "bytes": os.path.getsize(a.file),
                "sum_time": float(frame["t_s"].sum()),
                "sum_rates": float(frame["gz_dps"].sum()),
            },
            f,
        )


if __name__ == "__main__":
    main()
