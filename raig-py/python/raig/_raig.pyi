"""Typed stubs of the native module ``raig._raig`` (PyO3). Use the wrappers in ``raig``:
they check shapes and dtypes and name the argument in every error."""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

def filter_batch(
    rates: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64] | None,
    rate_hz: float | None,
    filter: str,
    motion: str | None,
    config_toml: str | None,
    config_origin: str,
    overrides: dict[str, bool | int | float | str] | None,
    calibration_s: float,
    sampling: str,
    full_scale_dps: float | None = None,
    input_names: list[str] | None = None,
    inputs: npt.NDArray[np.float64] | None = None,
) -> dict[str, Any]: ...

class NativeAttitude:
    def __init__(
        self,
        name: str | None,
        config_toml: str | None,
        config_origin: str,
        overrides: dict[str, Any] | None,
        sample_period_s: float,
        sampling: str,
        initial_force_mps2: list[float],
        full_scale_dps: list[float] | None = None,
    ) -> None: ...
    def push(
        self, t: float, rate_dps: list[float], specific_force_mps2: list[float]
    ) -> tuple[list[float], list[float], bool, bool]: ...
    @property
    def name(self) -> str: ...

class NativeFilter:
    def __init__(
        self,
        n_gyros: int,
        rate_hz: float | None,
        filter: str,
        motion: str | None,
        config_toml: str | None,
        config_origin: str,
        overrides: dict[str, bool | int | float | str] | None,
        calibration_s: float,
        sampling: str,
        sample_period_s: float | None,
        full_scale_dps: float | None = None,
    ) -> None: ...
    def calibrate(
        self,
        block: npt.NDArray[np.float64],
        t: npt.NDArray[np.float64] | None = None,
        input_names: list[str] | None = None,
        inputs: npt.NDArray[np.float64] | None = None,
    ) -> dict[str, Any]: ...
    def step(
        self,
        frame: npt.NDArray[np.float64],
        t: float | None = None,
        inputs: npt.NDArray[np.float64] | None = None,
    ) -> tuple[float, float | None, float]: ...
    def step_many(
        self,
        block: npt.NDArray[np.float64],
        t: npt.NDArray[np.float64] | None = None,
        inputs: npt.NDArray[np.float64] | None = None,
    ) -> dict[str, npt.NDArray[np.float64] | None]: ...
    def diagnostics(self) -> list[tuple[str, float]]: ...
    @property
    def frames_stepped(self) -> int: ...

def allan_native(
    y: npt.NDArray[np.float64],
    rate: float,
    kind: str,
    taus_name: str | None,
    taus_s: npt.NDArray[np.float64] | None,
    data_type: str,
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.uint64],
]: ...
def noise_terms_json(
    y: npt.NDArray[np.float64], rate: float, taus_name: str | None, data_type: str
) -> str: ...
def simulate_native(
    preset: str,
    config_toml: str | None,
    duration: str | None,
    seed: int | None,
    gyros: int | None,
) -> dict[str, Any]: ...
def body_axes_native(
    block: np.ndarray, columns: list[str], array_toml: str, axes: str
) -> dict[str, dict[str, Any]]: ...
def read_bag_native(path: str, array_toml: str, axes: str) -> dict[str, dict[str, Any]]: ...
def specific_force_native(
    block: np.ndarray, columns: list[str], array_toml: str
) -> dict[str, Any]: ...
def run_experiment_json(path: str, out: str, quick: bool, threads: int) -> str: ...
def filter_names() -> list[tuple[str, str]]: ...
def train_motion_json(
    truth_rate_dps: npt.NDArray[np.float64],
    sample_period_s: float,
    bin_dps: float,
    kernel_dps: float,
    exact_zero: bool,
    trained_from: str,
) -> str: ...
def toml_from_json(json: str) -> str: ...
def filter_config_toml(name: str) -> str: ...

def score_orientation_json(
    t: npt.NDArray[np.float64],
    estimate: npt.NDArray[np.float64],
    truth: npt.NDArray[np.float64],
    moving: npt.NDArray[np.float64] | None,
    align: str,
) -> str: ...
def score_gravity_json(
    t: npt.NDArray[np.float64],
    gyro_dps: npt.NDArray[np.float64],
    accel_g: npt.NDArray[np.float64],
    estimate: npt.NDArray[np.float64],
    rest_gyro_dps: float,
    rest_accel_g: float,
    largest_abs_dps: npt.NDArray[np.float64] | None = None,
    full_scale_dps: float | None = None,
) -> str: ...
def score_rest_drift_json(
    t: npt.NDArray[np.float64],
    gyro_dps: npt.NDArray[np.float64],
    accel_g: npt.NDArray[np.float64],
    heading_deg: npt.NDArray[np.float64],
    rest_gyro_dps: float,
    rest_accel_g: float,
) -> str: ...
def score_heading_json(
    estimate_deg: npt.NDArray[np.float64], truth_deg: npt.NDArray[np.float64]
) -> str: ...
