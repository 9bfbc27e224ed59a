"""filterpy's KalmanFilter on a case written by `raig-peer kalman`: same F = I, H = [1 | I],
Q = dt * Q_per_s, R, x0, P0; prints the estimated rates and the time per step as JSON."""

import argparse
import json
import time

import numpy as np
from filterpy.kalman import KalmanFilter


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--case", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    with open(args.case) as f:
        case = json.load(f)
    model = case["model"]
    n = model["n_gyros"]
    d = n + 1
    dt = model["dt_s"]
    kf = KalmanFilter(dim_x=d, dim_z=n)
    kf.F = np.eye(d)
    h = np.zeros((n, d))
    h[:, 0] = 1.0
    h[:, 1:] = np.eye(n)
    kf.H = h
    kf.Q = dt * np.array(model["q_per_s"]).reshape(d, d)
    kf.R = np.array(model["r"]).reshape(n, n)
    kf.x = np.array(model["x0"]).reshape(d, 1)
    kf.P = np.array(model["p0"]).reshape(d, d)
    readings = np.array(case["readings"])
    rates = np.empty(len(readings))
    start = time.perf_counter()
    for k, z in enumerate(readings):
        kf.predict()
        kf.update(z.reshape(n, 1))
        rates[k] = kf.x[0, 0]
    seconds = (time.perf_counter() - start) / max(len(readings), 1)
    import filterpy

    with open(args.out, "w") as f:
        json.dump(
            {
                "peer": f"filterpy {filterpy.__version__}",
                "rates": rates.tolist(),
                "seconds_per_step": seconds,
            },
            f,
        )


if __name__ == "__main__":
    main()
