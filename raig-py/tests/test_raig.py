"""pytest suite of the Python package: the same numbers as the `raig` command, streaming equal to
batch, allantools' values, bad input as ValueError naming the argument, the README example.

Needs the real recordings in ../shared/data beside the repository and the `raig` binary
(RAIG_BIN, else target/release/raig or target/debug/raig, as `cargo test` leaves it).
"""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import raig

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("RAIG_SHARED_DATA", ROOT.parent / "shared" / "data")) / "real"
EXP1 = DATA / "mimu4444-array" / "exp1.csv"
ADIS = DATA / "adis16405-static" / "session1.csv"
SCALE = 0.06097561  # 16.4 counts per deg/s, as the README's example passes it


def raig_bin() -> Path:
    if os.environ.get("RAIG_BIN"):
        return Path(os.environ["RAIG_BIN"])
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "raig"
        if p.exists():
            return p
    pytest.fail("no raig binary: build it (cargo build -p raig-cli) or set RAIG_BIN")


def read_columns(path: Path, names: list[str]) -> dict[str, np.ndarray]:
    """Columns of a CSV parsed with Python's float() (correctly rounded, like raig's reader)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        index = [header.index(n) for n in names]
        rows = [[float(row[i]) for i in index] for row in reader]
    table = np.array(rows)
    return {n: table[:, k] for k, n in enumerate(names)}


@pytest.fixture(scope="module")
def exp1() -> tuple[np.ndarray, np.ndarray]:
    assert EXP1.exists(), f"{EXP1} is missing (shared/data beside the repository)"
    with open(EXP1) as f:
        header = f.readline().strip().split(",")
    gyros = [c for c in header if re.fullmatch(r"imu\d_gz", c)]
    cols = read_columns(EXP1, ["t_s", *gyros])
    rates = np.column_stack([cols[g] for g in gyros]) * SCALE
    return cols["t_s"], rates


def test_version() -> None:
    assert re.fullmatch(r"\d+\.\d+\.\d+", raig.__version__)


@pytest.mark.parametrize("name", ["mean", "hmm", "kalman"])
def test_filter_is_bit_identical_to_the_cli(name: str, exp1, tmp_path: Path) -> None:
    t, rates = exp1
    out = tmp_path / f"{name}.csv"
    done = subprocess.run(
        [
            str(raig_bin()), "filter", str(EXP1), "--gyros", "imu*_gz", "--scale", str(SCALE),
            "--filter", name, "--calibration", "20s", "-o", str(out),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    cli = read_columns(out, ["t_s", "rate_dps", "heading_deg"])
    result = raig.filter(rates, t, filter=name, calibration_s=20.0)
    assert result.filter == name
    assert np.array_equal(result.t_s, cli["t_s"])
    assert np.array_equal(result.rate_dps, cli["rate_dps"]), np.abs(result.rate_dps - cli["rate_dps"]).max()
    assert np.array_equal(result.heading_deg, cli["heading_deg"])
    frames = re.search(r"calibration 20 s, (\d+) frames", done.stderr)
    assert frames and result.calibration["frames"] == int(frames.group(1))
    assert result.diagnostics["steps"] == len(t)


def test_stream_equals_batch(exp1) -> None:
    t, rates = exp1
    batch = raig.filter(rates, t, filter="hmm", calibration_s=20.0)
    # With the batch call's nominal period and full scale (detected from the clipping of the
    # whole log): bit for bit, block by block or frame by frame.
    assert batch.calibration["full_scale_dps"] == 32768 * 0.06097561
    same = dict(sample_period_s=batch.calibration["sample_period_s"],
                full_scale_dps=batch.calibration["full_scale_dps"])
    f = raig.Filter(8, filter="hmm", calibration_s=20.0, **same)
    cal = f.calibrate(rates[:1300], t[:1300])
    assert np.array_equal(cal["biases_dps"], batch.calibration["biases_dps"])
    parts = [f.step_many(rates[a:a + 1000], t[a:a + 1000]) for a in range(0, len(t), 1000)]
    assert np.array_equal(np.concatenate([p["rate_dps"] for p in parts]), batch.rate_dps)
    assert np.array_equal(np.concatenate([p["rate_std_dps"] for p in parts]), batch.rate_std_dps)
    assert np.array_equal(np.concatenate([p["heading_deg"] for p in parts]), batch.heading_deg)
    assert f.frames_stepped == len(t)
    g = raig.Filter(8, filter="hmm", calibration_s=20.0, **same)
    g.calibrate(rates[:1300], t[:1300])
    steps = [g.step(rates[k], t[k]) for k in range(3000)]
    assert np.array_equal([s[0] for s in steps], batch.rate_dps[:3000])
    assert np.array_equal([s[2] for s in steps], batch.heading_deg[:3000])
    # Without it the period is the calibration block's median; the estimates stay equal to
    # rounding.
    h = raig.Filter(8, filter="hmm", calibration_s=20.0,
                    full_scale_dps=batch.calibration["full_scale_dps"])
    h.calibrate(rates[:1300], t[:1300])
    free = h.step_many(rates, t)
    np.testing.assert_allclose(free["rate_dps"], batch.rate_dps, rtol=0, atol=1e-9)


def test_rate_hz_times_match_explicit_times() -> None:
    rng = np.random.default_rng(4)
    rates = 0.1 * rng.standard_normal((3000, 5)) + np.array([0.3, -0.2, 0.1, 0.0, 0.5])
    by_rate = raig.filter(rates, rate_hz=100.0, filter="mean", calibration_s=10.0)
    by_t = raig.filter(rates, np.arange(3000) / 100.0, filter="mean", calibration_s=10.0)
    assert np.array_equal(by_rate.rate_dps, by_t.rate_dps)
    assert np.array_equal(by_rate.t_s, np.arange(3000) / 100.0)
    stream = raig.Filter(5, rate_hz=100.0, filter="mean", calibration_s=10.0,
                         sample_period_s=by_rate.calibration["sample_period_s"])
    stream.calibrate(rates[:1000])
    assert np.array_equal(stream.step_many(rates)["rate_dps"], by_rate.rate_dps)


def test_every_registered_filter_runs_and_overrides_apply() -> None:
    sim = raig.simulate(duration="3min", seed=2, gyros=6)
    names = raig.filter_names()
    assert {"mean", "hmm", "kalman", "olc", "zupt-mean"} <= set(names)
    for name in names:
        r = raig.filter(sim["rates_dps"], sim["t_s"], filter=name, calibration_s=20.0)
        assert np.all(np.isfinite(r.rate_dps)), name
    # Overrides as --set takes them, also nested (__ for .), and a TOML or dict config.
    a = raig.filter(sim["rates_dps"], sim["t_s"], filter="kalman", calibration_s=20.0, rho=-0.01)
    b = raig.filter(sim["rates_dps"], sim["t_s"], calibration_s=20.0,
                    config={"type": "kalman", "correlation": {"type": "uniform", "rho": -0.01}})
    c = raig.filter(sim["rates_dps"], sim["t_s"], calibration_s=20.0,
                    config='type = "kalman"\ncorrelation = { type = "uniform", rho = -0.01 }\n')
    d = raig.filter(sim["rates_dps"], sim["t_s"], filter="kalman", calibration_s=20.0)
    assert np.array_equal(a.rate_dps, b.rate_dps) and np.array_equal(a.rate_dps, c.rate_dps)
    assert not np.array_equal(a.rate_dps, d.rate_dps)
    e = raig.filter(sim["rates_dps"], sim["t_s"], filter="hmm", calibration_s=20.0,
                    noise__sigma_dps=0.05)
    assert not np.array_equal(e.rate_dps, raig.filter(sim["rates_dps"], sim["t_s"],
                                                      calibration_s=20.0).rate_dps)
    assert 'type = "kalman"' in raig.filter_config("kalman")


def test_smoothing_runs_offline_and_is_refused_for_a_stream() -> None:
    sim = raig.simulate(duration="3min", seed=3, gyros=4)
    forward = raig.filter(sim["rates_dps"], sim["t_s"], filter="hmm", calibration_s=20.0)
    smoothed = raig.filter(sim["rates_dps"], sim["t_s"], filter="hmm", calibration_s=20.0,
                           smooth="fixed-interval")
    path = raig.filter(sim["rates_dps"], sim["t_s"], filter="hmm", calibration_s=20.0,
                       smooth="viterbi")
    assert np.all(np.isfinite(smoothed.rate_dps)) and smoothed.rate_std_dps is not None
    assert not np.array_equal(smoothed.rate_std_dps, forward.rate_std_dps)
    assert path.rate_std_dps is None and np.all(np.isfinite(path.heading_deg))
    with pytest.raises(ValueError, match="frame by frame cannot smooth"):
        stream = raig.Filter(4, rate_hz=100.0, filter="hmm", calibration_s=20.0,
                             smooth="viterbi")
        stream.calibrate(sim["rates_dps"][:2000])
    with pytest.raises(ValueError, match="lag"):
        raig.filter(sim["rates_dps"], sim["t_s"], filter="hmm", smooth="lag:2")


def test_simulate_is_seeded_and_has_truth() -> None:
    a = raig.simulate(duration="2min", seed=7, gyros=4)
    b = raig.simulate(duration=120.0, seed=7, gyros=4)
    c = raig.simulate(duration="2min", seed=8, gyros=4)
    assert a["rates_dps"].shape == (len(a["t_s"]), 4)
    assert a["rates_dps"].flags["C_CONTIGUOUS"]
    assert np.array_equal(a["rates_dps"], b["rates_dps"])
    assert not np.array_equal(a["rates_dps"], c["rates_dps"])
    assert a["truth_rate_dps"] is not None and len(a["truth_heading_deg"]) == len(a["t_s"])
    # The simulated gyros read the truth plus a bias of at most a few deg/s.
    err = a["rates_dps"] - a["truth_rate_dps"][:, None]
    assert np.abs(np.median(err, axis=0)).max() < 3.0


def test_allan_equals_allantools_on_the_adis16405() -> None:
    import allantools  # a test requirement (requirements-test.txt): missing is a failure
    y = read_columns(ADIS, ["gx_dps"])["gx_dps"]
    taus, devs, errs, ns = raig.allan(y, 100.0)
    t2, d2, e2, n2 = allantools.oadev(y, rate=100.0, data_type="freq", taus=taus)
    assert np.array_equal(np.round(taus * 100), np.round(np.asarray(t2) * 100))
    assert np.max(np.abs(devs - d2) / d2) < 1e-9
    assert np.array_equal(ns, np.asarray(n2).astype(np.uint64))
    np.testing.assert_allclose(errs, e2, rtol=1e-9)
    # allantools' own octave set: every tau it returns that raig also computes agrees.
    t3, d3, _, _ = allantools.oadev(y, rate=100.0, data_type="freq", taus="octave")
    common = np.isin(np.round(np.asarray(t3) * 100), np.round(taus * 100))
    assert common.sum() >= len(taus) - 1
    lookup = dict(zip(np.round(taus * 100), devs))
    for tau, d in zip(np.asarray(t3)[common], np.asarray(d3)[common]):
        assert abs(lookup[round(tau * 100)] - d) / d < 1e-9
    # Phase input and other kinds go through the same kernels.
    phase = np.concatenate([[0.0], np.cumsum(y) / 100.0])
    tp, dp, _, _ = raig.allan(phase, 100.0, data_type="phase")
    np.testing.assert_allclose(dp, devs, rtol=1e-9)
    for kind in ("adev", "mdev", "hdev", "ohdev"):
        tk, dk, _, _ = raig.allan(y[:200_000], 100.0, kind=kind, taus="decade")
        tq, dq, _, _ = getattr(allantools, kind)(y[:200_000], rate=100.0, data_type="freq", taus=tk)
        np.testing.assert_allclose(dk, dq, rtol=1e-9, err_msg=kind)


def test_noise_terms_of_the_adis16405() -> None:
    y = read_columns(ADIS, ["gx_dps"])["gx_dps"]
    terms = raig.noise_terms(y, 100.0)
    # The data README: ARW about 2.4 deg/sqrt(h), floor about 26 deg/h near 100 s.
    assert abs(terms["arw_deg_per_sqrt_h"]["value"] - 2.4) < 0.1
    assert 20 < terms["bias_stability_deg_per_h"] < 32
    assert 30 < terms["tau_at_minimum_s"] < 300


def test_the_lab_part_is_there_as_built() -> None:
    # CI installs the package twice: with the lab part (RAIG_EXPECT_LAB=1) and without (0).
    expected = os.environ.get("RAIG_EXPECT_LAB")
    if expected is None:
        pytest.skip("RAIG_EXPECT_LAB not set")
    assert raig.HAS_LAB == (expected == "1")


@pytest.mark.skipif(raig.HAS_LAB, reason="built with the lab part")
def test_without_the_lab_run_experiment_says_how_to_get_it(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="lab"):
        raig.run_experiment(tmp_path / "any.toml", tmp_path / "out")


@pytest.mark.skipif(not raig.HAS_LAB, reason="built without the lab part")
def test_run_experiment_returns_the_summary(tmp_path: Path) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(
        """
name = "small"
title = "a small comparison"
baseline = "mean"
[data]
type = "simulator"
preset = "paper-servo"
duration = "12min"
seed = 3
n_gyros = 4
[protocol]
period = "2min"
runs = 4
n = [1, 4]
calibration = "20s"
seed = 5
[[filters]]
label = "mean"
config = { type = "mean" }
[[filters]]
label = "raig"
config = { type = "hmm" }
"""
    )
    summary = raig.run_experiment(spec, tmp_path / "out")
    rows = summary.to_dict("records") if hasattr(summary, "to_dict") else summary["summary"]
    assert {(r["filter"], r["n"]) for r in rows} == {("mean", 1), ("mean", 4), ("raig", 1), ("raig", 4)}
    assert all(r["runs"] == 4 and r["mean_abs_error_deg"] > 0 for r in rows)
    assert (tmp_path / "out" / "results.csv").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(spec.read_text().replace("runs = 4", "runs = 0"))
    with pytest.raises(ValueError, match="runs"):
        raig.run_experiment(bad, tmp_path / "bad-out")


def _small():
    rng = np.random.default_rng(1)
    return 0.1 * rng.standard_normal((2000, 3))


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda r: raig.filter(r.astype(complex), rate_hz=100.0), r"^rates: .*dtype complex128"),
        (lambda r: raig.filter(np.array([["a", "b"]] * 3), rate_hz=100.0), r"^rates: .*dtype"),
        (lambda r: raig.filter(r[:, 0], rate_hz=100.0), r"^rates: expected a 2-D array"),
        (lambda r: raig.filter(np.where(np.arange(6000).reshape(2000, 3) == 4000, np.nan, r),
                               rate_hz=100.0), r"^rates: frame 1333: the rate of gyro `1` is NaN"),
        (lambda r: raig.filter(r, np.arange(1999) / 100.0), r"^t: expected 2000 times"),
        (lambda r: raig.filter(r, np.zeros(2000)), r"^rates: frame 1: time 0 s is not after"),
        (lambda r: raig.filter(r), r"^t: give the frame times"),
        (lambda r: raig.filter(r, rate_hz=-1.0), r"^rate_hz: expected a positive"),
        (lambda r: raig.filter(r, rate_hz=100.0, filter="magic"), r"unknown filter `magic`"),
        (lambda r: raig.filter(r, rate_hz=100.0, filter="kalman", q_bias=-1.0), r"q_bias"),
        (lambda r: raig.filter(r, rate_hz=100.0, no_such_key=1.0), r"no_such_key"),
        (lambda r: raig.filter(r, rate_hz=100.0, calibration_s=60.0), r"calibration period 60 s"),
        (lambda r: raig.filter(r, rate_hz=100.0, sampling="sometimes"), r"^sampling: "),
        (lambda r: raig.filter(r, rate_hz=100.0, config="/no/such/file.toml"), r"^config: cannot read"),
        (lambda r: raig.filter(r, rate_hz=100.0, config='type = "hmm"\nwindow = 3\n'), r"<string>"),
        (lambda r: raig.filter(r, rate_hz=100.0, config={"type": "hmm", "window": None}), r"^config: "),
        (lambda r: raig.filter(r, rate_hz=100.0, config={"type": "hmm", "windw": {"len": 64}}), r"windw"),
        (lambda r: raig.allan(r, 100.0), r"^y: expected a 1-D array"),
        (lambda r: raig.allan(r[:, 0], 100.0, kind="xdev"), r"^kind: unknown deviation"),
        (lambda r: raig.allan(r[:, 0], 100.0, taus="weekly"), r"^taus: unknown tau set"),
        (lambda r: raig.allan(r[:, 0], 100.0, taus=[1e6]), r"^taus: .* beyond the longest tau"),
        (lambda r: raig.allan(r[:, 0], 0.0), r"^rate: expected a positive"),
        (lambda r: raig.allan(np.full(100, np.nan), 100.0), r"^y: "),
        (lambda r: raig.simulate(preset="moon"), r"^preset: "),
        (lambda r: raig.simulate(duration="soon"), r"^duration: "),
        (lambda r: raig.Filter(0), r"^n_gyros: "),
    ],
)
def test_bad_input_raises_a_value_error_naming_it(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call(_small())


def test_a_refused_reset_is_reported_once() -> None:
    r = _small()
    r[:, 2] = 0.25  # a stuck gyro: zero calibration variance
    # The published Kalman filter (fault handling off) refuses it, once.
    with pytest.raises(ValueError) as caught:
        raig.filter(r, rate_hz=100.0, filter="kalman", calibration_s=10.0,
                    faults__enabled=False)
    text = str(caught.value)
    assert text.startswith("filter `kalman`: ")
    assert text.count("noise sigma of gyro 2") == 1, text
    # With fault handling (the default) it runs without that gyro and names it.
    fused = raig.filter(r, rate_hz=100.0, filter="kalman", calibration_s=10.0)
    assert np.all(np.isfinite(fused.rate_dps))
    assert fused.diagnostics["faults.gyro2.first_start_s"] == 0.0
    assert fused.diagnostics["faults.gyro2.excluded_fraction"] > 0.99


def test_streaming_bad_input() -> None:
    r = _small()
    f = raig.Filter(3, rate_hz=100.0, filter="hmm", calibration_s=10.0)
    with pytest.raises(ValueError, match="not calibrated"):
        f.step(r[0])
    with pytest.raises(ValueError, match=r"^block: expected 3 gyros"):
        f.calibrate(r[:, :2])
    f.calibrate(r[:1000])
    with pytest.raises(ValueError, match=r"^frame: .*gyro `2` is NaN"):
        f.step(np.array([0.0, 0.0, np.nan]))
    with pytest.raises(ValueError, match=r"^frame: frame 0: 4 gyro rates"):
        f.step(np.zeros(4))
    with pytest.raises(ValueError, match=r"^frame: frame 3: .*gyro `0` is inf"):
        f.step_many(np.vstack([r[:3], [np.inf, 0.0, 0.0]]))
    assert f.frames_stepped == 0  # a bad block is refused whole
    rate, std, heading = f.step(r[0])
    assert np.isfinite(rate) and std is not None and std > 0
    with pytest.raises(ValueError, match=r"^frame: frame 1: time 0 s is not after"):
        f.step(r[1], t=0.0)


def test_readme_python_example_runs(tmp_path: Path) -> None:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- python-example -->\s*```python\n(.*?)```", text, re.S)
    assert block, "README.md has no <!-- python-example --> block"
    code = block.group(1)
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "final heading" in done.stdout


def test_body_axes_read_the_raw_capture_as_the_board_frame() -> None:
    # exp1-raw.csv has each IMU in its own frame; through the shipped array file its body
    # axes are exp1.csv's board-frame columns, scaled, exactly.
    raw_path = EXP1.with_name("exp1-raw.csv")
    names = [f"imu{k}_g{a}" for k in range(8) for a in "xyz"]
    raw = read_columns(raw_path, names)
    board = read_columns(EXP1, names)
    block = np.column_stack([raw[n] for n in names])
    axes = raig.body_axes(block, ROOT / "arrays" / "mimu4444-raw.toml", columns=names)
    assert set(axes) == {"x", "y", "z"}
    scale = 0.060975609756097560
    for a in "xyz":
        assert axes[a]["gyro_names"] == [f"imu{k}" for k in range(8)]
        expected = np.column_stack([board[f"imu{k}_g{a}"] * scale for k in range(8)])
        assert np.array_equal(axes[a]["rates_dps"], expected)
    # Errors name the key.
    with pytest.raises(ValueError, match=r"imu `a`\.axes"):
        raig.body_axes(block[:, :3], '[[imu]]\nname = "a"\ngyro = { z = "imu0_gz" }\naxes = "x,x,z"\n', columns=names[:3])
    with pytest.raises(ValueError, match="columns"):
        raig.body_axes(block, ROOT / "arrays" / "mimu4444-raw.toml")


def test_specific_force_reads_the_raw_accelerometers_as_the_board_frame() -> None:
    # The accelerometers of exp1-raw.csv, mounted as the gyros, through the shipped array
    # file: exp1.csv's board-frame columns times the count scale, exactly; their mean at rest
    # is gravity.
    raw_path = EXP1.with_name("exp1-raw.csv")
    names = [f"imu{k}_a{a}" for k in range(8) for a in "xyz"]
    raw = read_columns(raw_path, names)
    board = read_columns(EXP1, names)
    block = np.column_stack([raw[n] for n in names])
    force = raig.specific_force(block, ROOT / "arrays" / "mimu4444-raw.toml", columns=names)
    assert force["imus"] == [f"imu{k}" for k in range(8)]
    assert force["per_imu_mps2"].shape == (8, len(block), 3)
    scale = 0.0047884033203125
    for k in range(8):
        expected = np.column_stack([board[f"imu{k}_a{a}"] * scale for a in "xyz"])
        assert np.array_equal(force["per_imu_mps2"][k], expected)
    g = np.linalg.norm(force["mean_mps2"][:60], axis=1).mean()
    assert abs(g - 9.80665) < 0.3
    # Errors name the key, or say that the array has no accelerometer.
    with pytest.raises(ValueError, match=r"imu `imu0`\.accel\.z"):
        raig.specific_force(block[:, :2], ROOT / "arrays" / "mimu4444-raw.toml", columns=names[:2])
    with pytest.raises(ValueError, match="no enabled IMU declares an accelerometer"):
        raig.specific_force(block[:, :3], '[[imu]]\nname = "a"\ngyro = { z = "imu0_az" }\n', columns=names[:3])


BROAD04 = DATA / "broad" / "04_undisturbed_slow_rotation_with_breaks_A.csv.gz"


def test_score_equals_the_cli_on_broad_and_exp1(tmp_path: Path) -> None:
    """raig.score_orientation and raig.score_gravity give what `raig score --json` writes, to
    the bit: on a BROAD trial, the mean filter's attitude against the optical truth; on the
    MIMU4444's exp1, its attitude's gravity consistency across the board's rests."""
    import json

    out = tmp_path / "b04.csv"
    subprocess.run(
        [
            str(raig_bin()), "filter", str(BROAD04), "--array", str(ROOT / "arrays" / "broad.toml"),
            "--axes", "xyz", "--calibration", "20s", "--filter", "mean", "-o", str(out),
        ],
        check=True, capture_output=True, text=True,
    )
    score_json = tmp_path / "score.json"
    subprocess.run(
        [
            str(raig_bin()), "score", str(out), "--recording", str(BROAD04),
            "--measure", "orientation", "--json", str(score_json),
        ],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(score_json.read_text())["result"]["score"]
    est = read_columns(out, ["t_s", "q_w", "q_x", "q_y", "q_z"])
    truth = np.loadtxt(BROAD04, delimiter=",", skiprows=1, usecols=(0, 10, 11, 12, 13, 14))
    rows = np.searchsorted(truth[:, 0], est["t_s"])
    assert np.array_equal(truth[rows, 0], est["t_s"])
    q = np.column_stack([est[c] for c in ["q_w", "q_x", "q_y", "q_z"]])
    py = raig.score_orientation(est["t_s"], q, truth[rows, 1:5], moving=truth[rows, 5])
    assert py == cli
    assert py["samples"] > 10000 and 0 < py["rmse_total_deg"] < 90

    with pytest.raises(ValueError, match="estimate: expected 4 columns"):
        raig.score_orientation(est["t_s"], q[:, :3], truth[rows, 1:5])
    with pytest.raises(ValueError, match="align"):
        raig.score_orientation(est["t_s"], q, truth[rows, 1:5], align="sideways")

    board = tmp_path / "exp1.csv"
    subprocess.run(
        [
            str(raig_bin()), "filter", str(EXP1), "--array", str(ROOT / "arrays" / "mimu4444-board.toml"),
            "--axes", "xyz", "--calibration", "20s", "--filter", "mean", "-o", str(board),
        ],
        check=True, capture_output=True, text=True,
    )
    gravity_json = tmp_path / "gravity.json"
    subprocess.run(
        [
            str(raig_bin()), "score", str(board), "--recording", str(EXP1), "--measure", "gravity",
            "--accel", "imu*_a{axis}", "--accel-scale", "0.00048828125",
            "--gyro", "imu*_g{axis}", "--gyro-scale", "0.06097560975609756",
            "--full-scale", "2000", "--json", str(gravity_json),
        ],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(gravity_json.read_text())["result"]["score"]
    est = read_columns(board, ["t_s", "q_w", "q_x", "q_y", "q_z"])
    names = [f"imu{k}_{kind}{axis}" for kind in "ga" for k in range(8) for axis in "xyz"]
    raw = read_columns(EXP1, ["t_s"] + names)
    rows = np.searchsorted(raw["t_s"], est["t_s"])

    def mean(kind: str, scale: float) -> np.ndarray:
        # The CLI's order: the sum over the IMUs, times the scale, over their count.
        return np.column_stack(
            [scale * sum(raw[f"imu{k}_{kind}{axis}"] for k in range(8)) / 8 for axis in "xyz"]
        )

    gyro, accel = mean("g", 0.06097560975609756), mean("a", 0.00048828125)
    q = np.column_stack([est[c] for c in ["q_w", "q_x", "q_y", "q_z"]])
    full_q = np.full((len(raw["t_s"]), 4), np.nan)
    full_q[rows] = q
    largest = np.max(
        np.abs(np.column_stack([raw[f"imu{k}_g{axis}"] for k in range(8) for axis in "xyz"])),
        axis=1,
    ) * 0.06097560975609756
    py = raig.score_gravity(
        raw["t_s"], gyro, accel, full_q, largest_abs_dps=largest, full_scale_dps=2000.0
    )
    assert py == cli
    assert len(py["moves"]) >= 19
    # The final hand motion saturates the gyros: reported, not averaged.
    assert py["saturated_moves"] >= 1 and py["moves"][-1]["saturated"]

    # The heading's drift through the same rests (the README's worked example), z gyros alone.
    z = tmp_path / "z.csv"
    subprocess.run(
        [
            str(raig_bin()), "filter", str(EXP1), "--gyros", "imu*_gz", "--scale", "0.06097561",
            "--calibration", "20s", "--filter", "mean", "-o", str(z),
        ],
        check=True, capture_output=True, text=True,
    )
    drift_json = tmp_path / "drift.json"
    subprocess.run(
        [
            str(raig_bin()), "score", str(z), "--recording", str(EXP1), "--measure", "rest-drift",
            "--accel", "imu*_a{axis}", "--accel-scale", "0.00048828125",
            "--gyro", "imu*_g{axis}", "--gyro-scale", "0.06097560975609756",
            "--json", str(drift_json),
        ],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(drift_json.read_text())["result"]["score"]
    est = read_columns(z, ["t_s", "heading_deg"])
    heading = np.full(len(raw["t_s"]), np.nan)
    heading[np.searchsorted(raw["t_s"], est["t_s"])] = est["heading_deg"]
    py = raig.score_rest_drift(raw["t_s"], gyro, accel, heading)
    assert py == cli
    assert py["rests"] >= 20 and py["drift_deg"] < -5
    with pytest.raises(ValueError, match="heading_deg: 3 rows for"):
        raig.score_rest_drift(raw["t_s"], gyro, accel, heading[:3])


# sensor_msgs/msg/Imu as rosbag2 stores it (ros2msg), for bags written by the PyPI writer.
IMU_MSGDEF = """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""

BAG_ARRAY = """
name = "pair"
[[imu]]
name = "a"
topic = "/a/imu"
[[imu]]
name = "b"
topic = "/b/imu"
axes = "-y,-x,-z"
"""


def _write_ros2_bag(path: Path, frames: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """A two-IMU bag at 100 Hz written by `mcap-ros2-support` (another implementation than
    raig's): 10 s at rest, then a turn about z; `/b` is mounted upside down and stamped 2 ms
    late. Returns the stamps (ns) and each IMU's angular velocity (frames, 2, 3), rad/s."""
    from mcap_ros2.writer import Writer

    rng = np.random.default_rng(7)
    start = 1_700_000_000_000_000_000
    stamps = start + np.arange(frames, dtype=np.int64) * 10_000_000
    t = (stamps - start) * 1e-9
    yaw = np.where(t > 10.0, 0.3 * np.sin(0.5 * (t - 10.0)), 0.0)
    rates = np.zeros((frames, 2, 3))
    rates[:, 0, 2] = yaw
    rates[:, 1, 2] = -yaw  # body z = -z of b
    rates += 0.002 * rng.standard_normal(rates.shape)
    accel = [[0.0, 0.0, 9.81], [0.0, 0.0, -9.81]]
    with open(path, "wb") as f:
        writer = Writer(f)
        schema = writer.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        for k, stamp in enumerate(stamps):
            for i, (topic, late) in enumerate([("/a/imu", 0), ("/b/imu", 2_000_000)]):
                ns = int(stamp) + late
                vec = lambda v: {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}  # noqa: E731
                writer.write_message(
                    topic,
                    schema,
                    {
                        "header": {
                            "stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                            "frame_id": topic[1:2],
                        },
                        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                        "orientation_covariance": [-1.0] + [0.0] * 8,
                        "angular_velocity": vec(rates[k, i]),
                        "angular_velocity_covariance": [0.0] * 9,
                        "linear_acceleration": vec(accel[i]),
                        "linear_acceleration_covariance": [0.0] * 9,
                    },
                    log_time=ns,
                    publish_time=ns,
                    sequence=k,
                )
        writer.finish()
    return stamps, rates


def test_read_bag_reads_a_bag_another_implementation_wrote(tmp_path: Path) -> None:
    bag = tmp_path / "pair.mcap"
    stamps, rates = _write_ros2_bag(bag)
    axes = raig.read_bag(bag, BAG_ARRAY, axes="xyz")
    z = axes["z"]
    assert z["gyro_names"] == ["a", "b"]
    assert z["start_stamp_ns"] == int(stamps[0])
    np.testing.assert_array_equal(z["t_s"], (stamps - stamps[0]) / 1e9)
    # rad/s into deg/s, b turned by its mounting (body z = -z, body x = -y).
    np.testing.assert_array_equal(z["rates_dps"][:, 0], rates[:, 0, 2] * (180.0 / np.pi))
    np.testing.assert_array_equal(z["rates_dps"][:, 1], -rates[:, 1, 2] * (180.0 / np.pi))
    np.testing.assert_array_equal(axes["x"]["rates_dps"][:, 1], -rates[:, 1, 1] * (180.0 / np.pi))
    with pytest.raises(ValueError, match=r"`imu `b`.topic` names topic `/missing/imu`"):
        raig.read_bag(bag, BAG_ARRAY.replace("/b/imu", "/missing/imu"), axes="z")


def test_the_fused_bag_decodes_with_mcap_ros2_as_the_csv_output(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / "pair.mcap"
    stamps, _ = _write_ros2_bag(bag)
    array = tmp_path / "pair.toml"
    array.write_text(BAG_ARRAY)
    outputs = {}
    for ext in ("csv", "mcap"):
        outputs[ext] = tmp_path / f"fused.{ext}"
        subprocess.run(
            [
                str(raig_bin()), "filter", str(bag), "--array", str(array), "--axes", "xyz",
                "--filter", "hmm", "--calibration", "5s", "-o", str(outputs[ext]),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
    names = [f"rate_{a}_dps" for a in "xyz"] + [f"rate_std_{a}_dps" for a in "xyz"]
    cli = read_columns(outputs["csv"], ["t_s", *names])
    with open(outputs["mcap"], "rb") as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert len(decoded) == len(cli["t_s"]) == len(stamps)
    assert {channel.topic for _, channel, _, _ in decoded} == {"/raig/imu"}
    assert {schema.name for schema, _, _, _ in decoded} == {"sensor_msgs/msg/Imu"}
    messages = [ros_msg for _, _, _, ros_msg in decoded]
    got_stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in messages])
    np.testing.assert_array_equal(got_stamps, stamps)
    np.testing.assert_array_equal(got_stamps, [record.log_time for _, _, record, _ in decoded])
    np.testing.assert_array_equal(
        got_stamps, int(stamps[0]) + np.round(cli["t_s"] * 1e9).astype(np.int64)
    )
    for k, a in enumerate("xyz"):
        rate = np.array([getattr(m.angular_velocity, a) for m in messages])
        np.testing.assert_array_equal(rate, np.radians(cli[f"rate_{a}_dps"]))
        var = np.array([m.angular_velocity_covariance[4 * k] for m in messages])
        np.testing.assert_array_equal(var, np.radians(cli[f"rate_std_{a}_dps"]) ** 2)
    first = messages[0]
    assert first.header.frame_id == "raig_body"
    assert first.orientation_covariance[0] == -1.0
    assert first.linear_acceleration_covariance[0] == -1.0
    assert all(first.angular_velocity_covariance[i] == 0.0 for i in (1, 2, 3, 5, 6, 7))


def test_attitude_pushed_frame_by_frame_gives_the_cli_s_6d_attitude(tmp_path: Path) -> None:
    # A simulated ground robot with accelerometers; `raig filter --axes xyz --attitude 6d`
    # writes its fused rates and attitude. raig.Attitude, pushed those rates and the array's
    # mean specific force (raig.specific_force) frame by frame, started on the calibration's
    # mean force, gives the same quaternions: to 1e-12, since the CLI's filter is built for the
    # whole log's median frame spacing and this one for the nominal 0.01 s.
    csv_path = tmp_path / "robot.csv"
    sim = subprocess.run(
        [str(raig_bin()), "simulate", "--body", "ground-robot", "--imus", "4", "--mountings",
         "mixed", "--duration", "60s", "--seed", "3", "-o", str(csv_path)],
        capture_output=True, text=True,
    )
    assert sim.returncode == 0, sim.stderr
    array = tmp_path / "robot.array.toml"
    out = tmp_path / "att.csv"
    done = subprocess.run(
        [str(raig_bin()), "filter", str(csv_path), "--array", str(array), "--axes", "xyz",
         "--attitude", "6d", "--calibration", "30s", "-o", str(out)],
        capture_output=True, text=True,
    )
    assert done.returncode == 0, done.stderr
    cli = read_columns(out, ["t_s", "rate_x_dps", "rate_y_dps", "rate_z_dps",
                             "q_w", "q_x", "q_y", "q_z", "rest"])
    names = [f"imu{k}_a{a}" for k in range(4) for a in "xyz"]
    accel = read_columns(csv_path, names)
    force = raig.specific_force(np.column_stack([accel[n] for n in names]), array, columns=names)
    mean = force["mean_mps2"]
    t = cli["t_s"]
    calibration = int(np.count_nonzero(t < 30.0))  # the calibration: the frames before 30 s
    attitude = raig.Attitude(
        "6d", sample_period_s=0.01, initial_force_mps2=mean[:calibration].mean(axis=0)
    )
    assert attitude.name == "6d"
    q = np.empty((len(t), 4))
    rest = np.empty(len(t))
    for k in range(len(t)):
        rates = [cli["rate_x_dps"][k], cli["rate_y_dps"][k], cli["rate_z_dps"][k]]
        q[k], _, rest[k], _ = attitude.push(t[k], rates, mean[k])
    expected = np.column_stack([cli["q_w"], cli["q_x"], cli["q_y"], cli["q_z"]])
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rest, cli["rest"])
    # The robot drove: the attitude moved far from its start.
    assert np.abs(q[-1] - q[0]).max() > 0.1
    # Bad frames and configs are refused naming the argument or key.
    with pytest.raises(ValueError, match="rate_dps"):
        attitude.push(t[-1] + 0.01, [float("nan"), 0.0, 0.0], mean[-1])
    with pytest.raises(ValueError, match=r"^t: "):
        attitude.push(t[0], [0.0, 0.0, 0.0], mean[-1])
    with pytest.raises(ValueError, match="tau_acc_s"):
        raig.Attitude("6d", sample_period_s=0.01, initial_force_mps2=[0, 0, 9.8], tau_acc_s=-1.0)
    with pytest.raises(ValueError, match="unknown attitude filter"):
        raig.Attitude("7d", sample_period_s=0.01, initial_force_mps2=[0, 0, 9.8])


def test_attitude_told_the_full_scale_reacquires_the_tilt_after_clipped_rates() -> None:
    # Rates at the full scale say a turn of 199 deg about x that gravity does not see. Told
    # the scale, the filter re-acquires its tilt from gravity (time constant 0.1 s); not told,
    # it follows gravity at its 3-s pace and is still far off 1 s later.
    def roll_after(full_scale_dps: float | None) -> float:
        a = raig.Attitude(
            "6d", sample_period_s=0.01, initial_force_mps2=[0, 0, 9.8],
            full_scale_dps=full_scale_dps,
        )
        t = 0.0
        for k in range(110):
            t = 0.01 * k
            a.push(t, [1990.0 if k >= 100 else 0.0, 0.0, 0.0], [0.0, 0.0, 9.8])
        for k in range(100):
            t += 0.01
            q, _, _, _ = a.push(t, [0.0, 0.0, 0.0], [0.0, 0.0, 9.8])
        return float(np.degrees(2 * np.arccos(min(1.0, abs(q[0])))))
    assert roll_after(2000.0) < 0.1
    assert roll_after(None) > 10.0
    with pytest.raises(ValueError, match="full_scale_dps"):
        raig.Attitude("6d", sample_period_s=0.01, initial_force_mps2=[0, 0, 9.8],
                      full_scale_dps=[2000.0, 0.0, 2000.0])


GATED = {
    "type": "hmm",
    "motion": {
        "type": "input-gated",
        "input": "motors_on",
        "on": {"type": "zero-velocity"},
        "off": {"type": "still-or-moving", "mean_rest_s": 3600.0},
    },
}


def test_inputs_reach_the_models_batch_and_streamed() -> None:
    rng = np.random.default_rng(11)
    frames = 6000
    t = np.arange(frames) / 100.0
    truth = np.where(t > 40.0, 5.0 * np.sin(t - 40.0), 0.0)
    rates = truth[:, None] + 0.05 * rng.standard_normal((frames, 3)) + np.array([0.01, -0.02, 0.0])
    motors = (t > 35.0).astype(float)
    # Always on: the gate is the plain filter, bit for bit.
    on = raig.filter(rates, t, config=GATED, calibration_s=20.0, inputs={"motors_on": np.ones(frames)})
    plain = raig.filter(rates, t, filter="hmm", calibration_s=20.0)
    assert np.array_equal(on.rate_dps, plain.rate_dps)
    gated = raig.filter(rates, t, config=GATED, calibration_s=20.0, inputs={"motors_on": motors})
    assert not np.array_equal(gated.rate_dps, plain.rate_dps)
    # Streamed with the same inputs: the batch call's estimates, block by block and frame by frame.
    same = dict(sample_period_s=gated.calibration["sample_period_s"],
                full_scale_dps=gated.calibration["full_scale_dps"])
    f = raig.Filter(3, config=GATED, calibration_s=20.0, **same)
    f.calibrate(rates[:2001], t[:2001], inputs={"motors_on": motors[:2001]})
    parts = [f.step_many(rates[a:a + 1000], t[a:a + 1000], inputs={"motors_on": motors[a:a + 1000]})
             for a in range(0, frames, 1000)]
    assert np.array_equal(np.concatenate([p["rate_dps"] for p in parts]), gated.rate_dps)
    g = raig.Filter(3, config=GATED, calibration_s=20.0, **same)
    g.calibrate(rates[:2001], t[:2001], inputs={"motors_on": motors[:2001]})
    steps = [g.step(rates[k], t[k], inputs={"motors_on": motors[k]})[0] for k in range(4500)]
    assert np.array_equal(steps, gated.rate_dps[:4500])
    with pytest.raises(ValueError, match="motors_on"):
        g.step(rates[4500], t[4500])


def test_bad_inputs_are_refused_naming_the_key() -> None:
    rates = np.zeros((3000, 2))
    with pytest.raises(ValueError, match=r"motion\.input.*armed|armed.*motion\.input"):
        raig.filter(rates, rate_hz=100.0, config={**GATED, "motion": {**GATED["motion"], "input": "armed"}},
                    calibration_s=10.0, inputs={"motors_on": np.ones(3000)})
    bad = np.ones(3000)
    bad[1234] = np.nan
    with pytest.raises(ValueError, match=r"inputs\[\"motors_on\"\]: frame 1234"):
        raig.filter(rates, rate_hz=100.0, config=GATED, calibration_s=10.0, inputs={"motors_on": bad})
    with pytest.raises(ValueError, match=r"inputs\['motors_on'\]: expected 3000 values"):
        raig.filter(rates, rate_hz=100.0, config=GATED, calibration_s=10.0, inputs={"motors_on": np.ones(10)})


def test_a_learned_model_trained_from_numpy_is_the_cli_s(tmp_path) -> None:
    rng = np.random.default_rng(3)
    # A servo-like truth: still, ramp to a random speed, hold, stop; 100 Hz.
    parts = []
    for _ in range(40):
        speed = rng.uniform(10.0, 60.0)
        parts += [np.zeros(300), np.linspace(0.0, speed, 50), np.full(150, speed)]
    truth = np.concatenate(parts)
    t = np.arange(len(truth)) / 100.0
    model = raig.train_motion(truth, 0.01, tmp_path / "py.json")
    assert model["sample_period_s"] == 0.01 and model["samples"] == len(truth) - 1
    csv_path = tmp_path / "truth.csv"
    with open(csv_path, "w") as f:
        f.write("t_s,g0,truth_rate_dps\n")
        for tk, xk in zip(t, truth):
            f.write(f"{float(tk)!r},0,{float(xk)!r}\n")
    out = subprocess.run([str(raig_bin()), "train-motion", str(csv_path), "-o", str(tmp_path / "cli.json")],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    cli = json.loads((tmp_path / "cli.json").read_text())
    for key in ("density", "to_zero", "stay_zero", "bins", "min_dps"):
        assert cli[key] == model[key], key
    # The CLI's period is the CSV times' median spacing, 0.01 to the last bits.
    assert abs(cli["sample_period_s"] - 0.01) < 1e-12
    # Applied at another period it is refused, naming both.
    rates = truth[:, None] + 0.05 * rng.standard_normal((len(truth), 2))
    with pytest.raises(ValueError, match=r"0\.010000 s \(100\.000 Hz\).*0\.016000 s \(62\.500 Hz\)"):
        raig.filter(rates, rate_hz=62.5, motion=f"learned:{tmp_path / 'py.json'}", calibration_s=2.0)
    with pytest.raises(ValueError, match="truth_rate_dps: sample 5"):
        raig.train_motion(np.where(np.arange(200) == 5, np.nan, 0.0), 0.01)
