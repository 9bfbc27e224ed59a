"""The orientation peers on one BROAD trial: VQF 6D and Fusion (gyroscope and accelerometer,
no magnetometer), each written as a raig-style CSV (t_s, q_w, q_x, q_y, q_z; body to earth,
scalar first) for `raig score --measure orientation --align heading`.

Usage: python orientation.py TRIAL.csv.gz OUT_PREFIX
writes OUT_PREFIX-vqf.csv and OUT_PREFIX-fusion.csv. `cargo xtask realdata` runs it.
"""

import csv
import gzip
import sys

import imufusion
import numpy as np
import vqf


def read_trial(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt", newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = np.array([[float(v) for v in row] for row in reader])
    col = {name: k for k, name in enumerate(header)}
    t = rows[:, col["t_s"]]
    gyro_dps = rows[:, [col["gx_dps"], col["gy_dps"], col["gz_dps"]]]
    acc_mps2 = rows[:, [col["ax_mps2"], col["ay_mps2"], col["az_mps2"]]]
    return t, gyro_dps, acc_mps2


def write(path, t, q):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "q_w", "q_x", "q_y", "q_z"])
        for tk, qk in zip(t, q):
            w.writerow([repr(float(tk))] + [repr(float(v)) for v in qk])


def main():
    trial, prefix = sys.argv[1], sys.argv[2]
    t, gyro_dps, acc_mps2 = read_trial(trial)
    dt = float(np.median(np.diff(t)))
    # VQF 6D with its defaults (rest detection and bias estimation on).
    q_vqf = vqf.VQF(dt).updateBatch(
        np.ascontiguousarray(np.radians(gyro_dps)), np.ascontiguousarray(acc_mps2)
    )["quat6D"]
    write(f"{prefix}-vqf.csv", t, q_vqf)
    # Fusion with its defaults, its gyroscope bias (offset) correction as its README shows,
    # east-north-up like BROAD's truth; gyroscope in deg/s, accelerometer in g.
    rate = 1.0 / dt
    bias = imufusion.Bias()
    bias.set_settings(imufusion.BiasSettings(sample_rate=rate))
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(
        imufusion.AhrsSettings(sample_rate=rate, convention=imufusion.CONVENTION_ENU)
    )
    acc_g = acc_mps2 / 9.80665
    q_fusion = np.empty((len(t), 4))
    for k in range(len(t)):
        g = bias.update(np.ascontiguousarray(gyro_dps[k]))
        ahrs.update_no_magnetometer(g, np.ascontiguousarray(acc_g[k]))
        q_fusion[k] = ahrs.get_quaternion()
    write(f"{prefix}-fusion.csv", t, q_fusion)


if __name__ == "__main__":
    main()
