"""hmmlearn's scaled forward pass (`_hmmc.forward_scaling`, its C++ core) on the arrays written
by `raig-peer hmm-dense`; prints the log-likelihood and the best time per step as JSON."""

import argparse
import json
import time

import numpy as np
from hmmlearn import _hmmc


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--dir", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    with open(f"{args.dir}/raig.json") as f:
        meta = json.load(f)
    k, frames = meta["states"], meta["frames"]
    transition = np.fromfile(f"{args.dir}/transition.f64", dtype="<f8").reshape(k, k)
    likelihood = np.fromfile(f"{args.dir}/likelihood.f64", dtype="<f8").reshape(frames, k)
    start = np.full(k, 1.0 / k)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        log_prob, _, _ = _hmmc.forward_scaling(start, transition, likelihood)
        best = min(best, time.perf_counter() - t0)
    import hmmlearn

    with open(args.out, "w") as f:
        json.dump(
            {
                "peer": f"hmmlearn {hmmlearn.__version__}",
                "log_likelihood": float(log_prob),
                "seconds_per_step": best / frames,
            },
            f,
        )


if __name__ == "__main__":
    main()
