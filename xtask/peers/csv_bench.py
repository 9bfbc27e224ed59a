"""pandas side of `cargo xtask bench csv`: writes the shared two-column CSV once (seeded: a
time column at 100 Hz and one gyro of white noise, 201 MB at 9 million rows), times
`pandas.read_csv` on it (with `--one-core` pinned to one core, since pandas 3 parses on
several) and writes its column sums for the comparison; with `--allan`, also the whole job
of an Allan analysis (`read_csv`, then `allantools.oadev` at octave taus), whose deviations
it writes too."""
import argparse
import json
import os
import time

import allantools
import numpy as np
import pandas as pd


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rows", type=int, required=True)
    p.add_argument("--file", required=True, help="the CSV (written when missing)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", required=True, help="where to write the JSON result")
    p.add_argument("--allan", action="store_true", help="also time read_csv + allantools.oadev")
    p.add_argument("--rate-hz", type=float, default=100.0)
    p.add_argument(
        "--one-core",
        action="store_true",
        help="pin this process to one core first (pandas 3 reads on several threads)",
    )
    a = p.parse_args()
    if a.one_core:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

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
    out = {
        "peer": "pandas " + pd.__version__,
        "cores": len(os.sched_getaffinity(0)),
        "seconds": best,
        "rows": int(len(frame)),
        "bytes": os.path.getsize(a.file),
        "sum_time": float(frame["t_s"].sum()),
        "sum_rates": float(frame["gz_dps"].sum()),
    }
    if a.allan:
        best_allan = float("inf")
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            frame = pd.read_csv(a.file)
            taus, dev, _err, ns = allantools.oadev(
                frame["gz_dps"].to_numpy(), rate=a.rate_hz, data_type="freq", taus="octave"
            )
            best_allan = min(best_allan, time.perf_counter() - t0)
        out["allan_peer"] = "pandas " + pd.__version__ + " + allantools " + allantools.__version__
        out["allan_seconds"] = best_allan
        out["allan_m"] = np.round(np.asarray(taus) * a.rate_hz).astype(int).tolist()
        out["allan_oadev"] = np.asarray(dev).tolist()
    with open(a.out, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
