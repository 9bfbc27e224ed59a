"""raig: fuse an array of cheap MEMS gyroscopes into one better angular rate and heading.

numpy in, numpy out. Every function runs the same Rust crates as the ``raig`` command (no
second implementation), with the GIL released while it works. Units are in the names:
``_dps`` deg/s, ``_deg`` degrees, ``_s`` seconds, ``_hz`` hertz.

- :func:`filter` fuses a whole recording (frames x gyros) with any filter the CLI knows;
- :class:`Filter` does the same frame by frame for online use, and :class:`Attitude` turns
  three fused body rates and the accelerometers' specific force into an attitude, frame by
  frame (``raig filter --axes xyz --attitude 6d``);
- :func:`allan` and :func:`noise_terms` characterise gyro noise (Allan deviation, IEEE-952);
- :func:`simulate` runs the simulated 72-gyro testbed of the paper;
- :func:`body_axes` reads body axes of an array of mounted IMUs through an array file;
- :func:`run_experiment` runs a declarative experiment file.

Errors in arrays, parameters or configs raise ``ValueError`` with the message the CLI prints.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from . import _raig

__version__: str = _raig.__version__

#: Whether this build has the package's lab part (``run_experiment``): the ``lab`` feature of
#: raig-py, on by default.
HAS_LAB: bool = hasattr(_raig, "run_experiment_json")

__all__ = [
    "HAS_LAB",
    "Attitude",
    "Filter",
    "FilterResult",
    "__version__",
    "allan",
    "body_axes",
    "read_bag",
    "specific_force",
    "filter",
    "filter_config",
    "filter_names",
    "train_motion",
    "noise_terms",
    "run_experiment",
    "score_gravity",
    "score_rest_drift",
    "score_heading",
    "score_orientation",
    "simulate",
]


def _float_array(value: Any, name: str, ndim: int) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``ndim`` dimensions (a copy only when the
    dtype or layout needs one), or a ValueError naming ``name``."""
    if isinstance(value, np.ndarray):
        array = value
    else:
        try:
            array = np.asarray(value)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{name}: expected a numeric array, {e}") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(
            f"{name}: expected a real numeric array (float64 preferred), found dtype {array.dtype}"
        )
    if array.ndim != ndim:
        shape = "(frames, gyros)" if ndim == 2 else "(samples,)"
        raise ValueError(
            f"{name}: expected a {ndim}-D array {shape}, found shape {tuple(array.shape)}"
        )
    return np.ascontiguousarray(array, dtype=np.float64)


def _inputs_block(inputs: Any, frames: int) -> tuple[list[str] | None, np.ndarray | None]:
    """A mapping of input names to one value per frame as (names, (frames, inputs) array), or
    (None, None); a ValueError names the input at fault."""
    if inputs is None:
        return None, None
    if not hasattr(inputs, "items"):
        raise ValueError(
            f"inputs: expected a mapping of input names to arrays, found {type(inputs).__name__}"
        )
    names = [str(k) for k in inputs]
    if not names:
        return None, None
    columns = []
    for name, value in inputs.items():
        column = _float_array(value, f"inputs[{name!r}]", 1)
        if column.shape[0] != frames:
            raise ValueError(
                f"inputs[{name!r}]: expected {frames} values (one per frame), found {column.shape[0]}"
            )
        columns.append(column)
    return names, np.ascontiguousarray(np.column_stack(columns), dtype=np.float64)


def _config_args(config: Any) -> tuple[str | None, str]:
    """A filter config given as a dict, TOML text or a path: (TOML text, where it came from)."""
    if config is None:
        return None, "<config>"
    if isinstance(config, Mapping):
        try:
            text = json.dumps(config, allow_nan=True)
        except (TypeError, ValueError) as e:
            raise ValueError(f"config: the dict cannot be written as a config: {e}") from None
        return _raig.toml_from_json(text), "<dict>"
    if isinstance(config, os.PathLike) or (
        isinstance(config, str) and "\n" not in config and "=" not in config
    ):
        path = os.fspath(config)
        try:
            with open(path, encoding="utf-8") as f:
                return f.read(), path
        except OSError as e:
            raise ValueError(f"config: cannot read {path}: {e.strerror}") from None
    if isinstance(config, str):
        return config, "<string>"
    raise ValueError(
        f"config: expected a dict, TOML text or a path, found {type(config).__name__}"
    )


def _overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword overrides as ``--set`` keys: ``noise__sigma_dps`` is ``noise.sigma_dps``."""
    return {key.replace("__", "."): value for key, value in overrides.items()}


def _native_choice(
    rate_hz: float | None,
    filter: str,
    motion: str | None,
    config: Any,
    overrides: Mapping[str, Any],
    calibration_s: float,
    sampling: str,
) -> tuple[Any, ...]:
    """The filter-choice arguments both native entry points take, in their order."""
    text, origin = _config_args(config)
    return (
        None if rate_hz is None else float(rate_hz),
        filter,
        motion,
        text,
        origin,
        _overrides(overrides),
        float(calibration_s),
        sampling,
    )


@dataclass
class FilterResult:
    """A fused recording: one value per frame, plus what the filter started from."""

    t_s: np.ndarray
    """Frame times, s."""
    rate_dps: np.ndarray
    """Fused angular rate, deg/s."""
    heading_deg: np.ndarray
    """Integrated heading, deg (0 at the first frame)."""
    rate_std_dps: np.ndarray | None
    """Posterior standard deviation of the rate, deg/s, where the filter has one."""
    filter: str
    """The filter's name."""
    calibration: dict[str, Any]
    """The stationary calibration: ``biases_dps``, ``noise_std_dps``, ``sample_period_s``,
    ``frames``, ``period_s``, ``warnings``."""
    diagnostics: dict[str, float] = field(default_factory=dict)
    """The filter's end-of-run counters (re-initialisations, dropped mass, ...)."""

    @property
    def warnings(self) -> list[str]:
        """Warnings about the calibration segment (e.g. it does not look stationary)."""
        return list(self.calibration.get("warnings", []))

    def to_dict(self) -> dict[str, np.ndarray]:
        """The columns ``raig filter`` writes, for ``pandas.DataFrame(result.to_dict())``."""
        out = {"t_s": self.t_s, "rate_dps": self.rate_dps, "heading_deg": self.heading_deg}
        if self.rate_std_dps is not None:
            out["rate_std_dps"] = self.rate_std_dps
        return out


def filter(
    rates: Any,
    t: Any = None,
    rate_hz: float | None = None,
    filter: str = "hmm",
    calibration_s: float = 30.0,
    config: Any = None,
    *,
    motion: str | None = None,
    sampling: str = "instantaneous",
    full_scale_dps: float | None = None,
    inputs: Any = None,
    **overrides: Any,
) -> FilterResult:
    """Fuse a recording of ``n`` gyros into one rate and heading.

    Parameters
    ----------
    rates : array (frames, gyros), deg/s
        One row per frame, one column per gyro, already in deg/s (multiply raw counts by the
        scale first). NaN or infinite values are refused.
    t : array (frames,), s, optional
        Frame times (strictly increasing). Without it, give ``rate_hz``: frame ``k`` is at
        ``k / rate_hz`` s.
    rate_hz : float, optional
        Sample rate, Hz, when ``t`` is not given.
    filter : str
        A filter name as ``raig filter --filter`` takes it (see :func:`filter_names`).
    calibration_s : float
        Length of the stationary segment at the start that calibrates biases and noise, s.
    config : dict, TOML text or path, optional
        A full filter config (``type = "hmm"`` and its keys); replaces ``filter``.
    motion : str, optional
        The hmm filter's motion model: ``zero-velocity``, ``uninformative`` or
        ``learned:PATH``.
    sampling : str
        ``instantaneous`` (trapezoid heading) or ``interval-mean`` (rectangle sums).
    full_scale_dps : float, optional
        The gyros' full scale, deg/s (``raig filter --full-scale``): readings within 1% of it
        are saturated and left out. Default: the data's clipping level when obviously clipped.
    inputs : mapping of str to array (frames,), optional
        The recording's inputs (``raig filter --inputs``): signals other than gyros, such as a
        motors-on flag or a wheel-odometry rate, handed to the models every frame by name
        (``input = "motors_on"`` in a model's config). NaN or infinite values are refused.
    **overrides
        Config keys as ``raig filter --set`` takes them, e.g. ``rho=-0.01``,
        ``noise__sigma_dps=0.05`` (``__`` stands for ``.``).

    Returns
    -------
    FilterResult
        Bit-identical to ``raig filter`` on the same frames.
    """
    rates = _float_array(rates, "rates", 2)
    t_array = None if t is None else _float_array(t, "t", 1)
    input_names, input_values = _inputs_block(inputs, rates.shape[0])
    out = _raig.filter_batch(
        rates,
        t_array,
        *_native_choice(rate_hz, filter, motion, config, overrides, calibration_s, sampling),
        None if full_scale_dps is None else float(full_scale_dps),
        input_names,
        input_values,
    )
    return FilterResult(
        t_s=out["t_s"],
        rate_dps=out["rate_dps"],
        heading_deg=out["heading_deg"],
        rate_std_dps=out["rate_std_dps"],
        filter=out["filter"],
        calibration=out["calibration"],
        diagnostics=dict(out["diagnostics"]),
    )


class Filter:
    """A filter for online use: calibrate once, then step frames as they arrive.

    >>> f = raig.Filter(n_gyros=8, rate_hz=62.5, filter="hmm", calibration_s=20.0)
    >>> f.calibrate(first_20_s)          # (frames, gyros), deg/s
    >>> rate, std, heading = f.step(frame)
    >>> block = f.step_many(frames)      # dict of arrays

    Calibrating on the first ``calibration_s`` of a log and then stepping every frame of it
    (the calibration frames included) gives :func:`filter`'s estimates; bit for bit when
    ``sample_period_s`` is the batch call's ``result.calibration["sample_period_s"]`` (without
    it, the nominal period is the calibration block's median spacing, which a whole log's
    median may differ from in the last bits) and ``full_scale_dps`` its
    ``result.calibration["full_scale_dps"]`` (the batch call detects clipping in the whole log;
    a stream sees only the calibration block, so give the sensors' full scale).
    """

    def __init__(
        self,
        n_gyros: int,
        rate_hz: float | None = None,
        filter: str = "hmm",
        calibration_s: float = 30.0,
        config: Any = None,
        *,
        motion: str | None = None,
        sampling: str = "instantaneous",
        sample_period_s: float | None = None,
        full_scale_dps: float | None = None,
        **overrides: Any,
    ) -> None:
        if not isinstance(n_gyros, (int, np.integer)) or isinstance(n_gyros, bool) or n_gyros < 1:
            raise ValueError(f"n_gyros: expected a positive integer, found {n_gyros!r}")
        self.n_gyros = int(n_gyros)
        self.rate_hz = rate_hz
        self._native = _raig.NativeFilter(
            int(n_gyros),
            *_native_choice(rate_hz, filter, motion, config, overrides, calibration_s, sampling),
            None if sample_period_s is None else float(sample_period_s),
            None if full_scale_dps is None else float(full_scale_dps),
        )
        self.calibration: dict[str, Any] | None = None
        self._input_names: list[str] = []

    def calibrate(self, block: Any, t: Any = None, inputs: Any = None) -> dict[str, Any]:
        """Calibrate on the first ``calibration_s`` of ``block`` (frames, gyros), deg/s, and
        (re)start the filter; returns the calibration (biases, noise, warnings). Without ``t``
        the block's frames are timed ``k / rate_hz``. ``inputs`` (a mapping of names to one
        value per frame, as :func:`filter` takes it) declares the inputs every later frame
        gives."""
        block = _float_array(block, "block", 2)
        t_array = None if t is None else _float_array(t, "t", 1)
        names, values = _inputs_block(inputs, block.shape[0])
        self.calibration = self._native.calibrate(block, t_array, names, values)
        self._input_names = names or []
        return self.calibration

    def _frame_inputs(self, inputs: Any) -> np.ndarray | None:
        """One frame's inputs, a mapping of the calibration's input names to numbers."""
        if not self._input_names and inputs is None:
            return None
        if not hasattr(inputs, "items") or set(inputs) != set(self._input_names):
            raise ValueError(
                f"inputs: expected a value for each of the calibration's inputs "
                f"({', '.join(self._input_names) or 'none'}), found "
                f"{sorted(inputs) if hasattr(inputs, 'items') else type(inputs).__name__}"
            )
        return np.array([float(inputs[name]) for name in self._input_names], dtype=np.float64)

    def step(
        self, frame: Any, t: float | None = None, inputs: Any = None
    ) -> tuple[float, float | None, float]:
        """Step one frame (gyros,), deg/s, at time ``t`` s (default: the next ``k / rate_hz``,
        ``k`` counting frames stepped since calibration), with the frame's ``inputs`` (a
        mapping of the calibration's input names to numbers). Returns ``(rate_dps,
        rate_std_dps or None, heading_deg)``."""
        frame = _float_array(frame, "frame", 1)
        return self._native.step(
            frame, None if t is None else float(t), self._frame_inputs(inputs)
        )

    def step_many(
        self, block: Any, t: Any = None, inputs: Any = None
    ) -> dict[str, np.ndarray | None]:
        """Step every frame of ``block`` (frames, gyros), deg/s, with ``inputs`` (a mapping of
        the calibration's input names to one value per frame); returns ``t_s``, ``rate_dps``,
        ``heading_deg`` and ``rate_std_dps`` (None where the filter has none). The block is
        checked whole before any frame is stepped."""
        block = _float_array(block, "block", 2)
        t_array = None if t is None else _float_array(t, "t", 1)
        if inputs is not None and (
            not hasattr(inputs, "items") or set(inputs) != set(self._input_names)
        ):
            found = sorted(inputs) if hasattr(inputs, "items") else type(inputs).__name__
            raise ValueError(
                f"inputs: expected the calibration's inputs "
                f"({', '.join(self._input_names) or 'none'}), found {found}"
            )
        _, values = _inputs_block(
            None if inputs is None else {n: inputs[n] for n in self._input_names}, block.shape[0]
        )
        return self._native.step_many(block, t_array, values)

    def diagnostics(self) -> dict[str, float]:
        """The filter's counters since calibration."""
        return dict(self._native.diagnostics())

    @property
    def frames_stepped(self) -> int:
        """Frames stepped since the last calibration."""
        return self._native.frames_stepped


class Attitude:
    """An attitude filter for online use: body to an earth frame with z up, from the fused
    body rates (deg/s) and the specific force (m/s^2) of each frame, started level on the mean
    specific force at rest; without a magnetometer the heading is relative to the start. It
    is what ``raig filter --axes xyz --attitude 6d`` runs on its fused rates and the array's
    mean specific force (:func:`specific_force`), so the same frames give the same estimates.

    >>> a = raig.Attitude("6d", sample_period_s=0.01, initial_force_mps2=force_at_rest)
    >>> q_wxyz, bias_dps, rest, accel_used = a.push(t, [rate_x, rate_y, rate_z], [fx, fy, fz])

    ``config`` (a dict, TOML text or a path) replaces the named filter; keyword overrides set
    its keys (``tau_acc_s=2.0``). ``sampling`` is how the rates were sampled, as for
    :class:`Filter`. ``full_scale_dps`` (one rate, or body x, y, z, deg/s) is the gyros' full
    scale: a frame with a fused rate there has clipped rates, after which the filter
    re-acquires its tilt from gravity, as ``raig filter`` does with the scale it detects or
    is given.
    """

    def __init__(
        self,
        filter: str | None = "6d",
        *,
        sample_period_s: float,
        initial_force_mps2: Sequence[float],
        config: Any = None,
        sampling: str = "instantaneous",
        full_scale_dps: float | Sequence[float] | None = None,
        **overrides: Any,
    ) -> None:
        text, origin = _config_args(config)
        force = _float_array(initial_force_mps2, "initial_force_mps2", 1)
        if force.shape != (3,):
            raise ValueError(
                f"initial_force_mps2: expected 3 numbers (body x, y, z), found {force.shape[0]}"
            )
        scale = None
        if full_scale_dps is not None:
            scale = np.broadcast_to(np.asarray(full_scale_dps, dtype=np.float64), (3,))
            if scale.ndim != 1 or scale.shape != (3,):
                raise ValueError(
                    f"full_scale_dps: expected one rate or 3 (body x, y, z), found {np.shape(full_scale_dps)}"
                )
        self._native = _raig.NativeAttitude(
            filter,
            text,
            origin,
            _overrides(overrides),
            float(sample_period_s),
            sampling,
            [float(v) for v in force],
            None if scale is None else [float(v) for v in scale],
        )

    def push(
        self, t: float, rate_dps: Sequence[float], specific_force_mps2: Sequence[float]
    ) -> tuple[np.ndarray, np.ndarray, bool, bool]:
        """The frame at time ``t`` s: its fused body rates (x, y, z, deg/s) and specific force
        (x, y, z, m/s^2; a non-finite one is not used). Returns ``(q_wxyz, bias_dps, rest,
        accel_used)``: the attitude, the residual bias of the rates the filter subtracted, and
        whether it takes the body to be at rest and used this frame's specific force."""
        rates = _float_array(rate_dps, "rate_dps", 1)
        force = np.asarray(specific_force_mps2, dtype=np.float64)
        if rates.shape != (3,) or force.shape != (3,):
            raise ValueError(
                f"rate_dps and specific_force_mps2: expected 3 numbers each, found {rates.shape} and {force.shape}"
            )
        q, bias, rest, used = self._native.push(
            float(t), [float(v) for v in rates], [float(v) for v in force]
        )
        return np.array(q), np.array(bias), rest, used

    @property
    def name(self) -> str:
        """The attitude filter's registered name."""
        return self._native.name


def allan(
    y: Any,
    rate: float = 1.0,
    kind: str = "oadev",
    taus: str | Sequence[float] | np.ndarray = "octave",
    data_type: str = "freq",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Allan-family deviation of one series, in allantools' return order.

    Parameters
    ----------
    y : array (samples,)
        Rates (``data_type="freq"``, e.g. deg/s) or angles (``data_type="phase"``).
        Note: allantools' own default is ``phase``; raig's is ``freq``, what a gyro logs.
    rate : float
        Sample rate, Hz.
    kind : str
        ``adev``, ``oadev``, ``mdev``, ``hdev`` or ``ohdev``.
    taus : str or array of s
        ``octave``, ``decade``, ``all``, ``log:N``, or taus in seconds (each rounded to a
        multiple of the sample period; one beyond the longest computable tau is an error).

    Returns
    -------
    (taus, devs, errors, ns)
        As ``allantools.<kind>`` returns them: taus s, deviations (units of ``y``), errors
        ``dev / sqrt(n)`` (allantools' simple error, not a chi-squared interval), and the
        number of terms of each.
    """
    y = _float_array(y, "y", 1)
    if isinstance(taus, str):
        name, taus_s = taus, None
    else:
        name, taus_s = None, _float_array(taus, "taus", 1)
    return _raig.allan_native(y, float(rate), kind, name, taus_s, data_type)


def noise_terms(
    y: Any, rate: float = 1.0, taus: str = "octave", data_type: str = "freq"
) -> dict[str, Any]:
    """IEEE-952 noise terms of one gyro's rates (deg/s), as ``raig noise --json`` reports them:
    ``arw_deg_per_sqrt_h``, ``bias_instability_deg_per_h``, ``bias_stability_deg_per_h``,
    ``tau_at_minimum_s``, ``rrw_deg_per_h_per_sqrt_h``, the five-term ``fit`` and ``kalibr``
    parameters. ``octave`` taus become 10 per decade, as for ``raig noise``."""
    y = _float_array(y, "y", 1)
    return json.loads(_raig.noise_terms_json(y, float(rate), taus, data_type))


def _rows(value: Any, name: str, width: int) -> np.ndarray:
    """``value`` as a (samples, width) float64 array, or a ValueError naming ``name``."""
    array = _float_array(value, name, 2)
    if array.shape[1] != width:
        raise ValueError(f"{name}: expected {width} columns, found shape {tuple(array.shape)}")
    return array


def score_orientation(
    t: Any, estimate: Any, truth: Any, moving: Any = None, align: str = "full"
) -> dict[str, Any]:
    """BROAD's orientation measure, as ``raig score --measure orientation`` computes it.

    ``estimate`` and ``truth`` are (samples, 4) quaternions, scalar first (``truth`` body to
    earth, z up; NaN where tracking was lost); ``moving`` (samples,) selects the samples
    scored (nonzero: in motion), all when None. The estimate is aligned to the truth at the
    first sample scored: ``"full"`` (a gyro-only attitude such as raig's), ``"heading"`` (an
    estimate that knows gravity) or ``"none"``. Returns ``samples``, ``aligned_at_s`` and the
    RMSEs ``rmse_total_deg``, ``rmse_heading_deg``, ``rmse_inclination_deg``, and
    ``mean_abs_heading_deg``."""
    t = _float_array(t, "t", 1)
    m = None if moving is None else _float_array(moving, "moving", 1)
    return json.loads(
        _raig.score_orientation_json(
            t, _rows(estimate, "estimate", 4), _rows(truth, "truth", 4), m, align
        )
    )


def score_gravity(
    t: Any,
    gyro_dps: Any,
    accel_g: Any,
    estimate: Any,
    rest_gyro_dps: float = 0.3,
    rest_accel_g: float = 0.01,
    largest_abs_dps: Any = None,
    full_scale_dps: float | None = None,
) -> dict[str, Any]:
    """Gravity consistency across rests, as ``raig score --measure gravity`` computes it.

    ``gyro_dps`` and ``accel_g`` are (samples, 3) (the mean over an array's IMUs, deg/s and
    g), ``estimate`` (samples, 4) the estimated orientations at the same samples (a row of NaN
    where there is none: a rest whose middle sample has none is not scored). Rests are
    1-s blocks whose gyro and accelerometer standard deviations per axis are below
    ``rest_gyro_dps`` and ``rest_accel_g``, at least two in a row. With ``largest_abs_dps``
    (per sample, the largest absolute reading of any gyro, deg/s) and ``full_scale_dps``
    (``--full-scale``), a move with a gyro within 1% of full scale is reported as saturated
    and left out of the mean. Returns ``holds``, ``moves`` (each ``from_s``, ``to_s``,
    ``error_deg``, ``saturated``), ``saturated_moves`` and ``mean_error_deg``."""
    return json.loads(
        _raig.score_gravity_json(
            _float_array(t, "t", 1),
            _rows(gyro_dps, "gyro_dps", 3),
            _rows(accel_g, "accel_g", 3),
            _rows(estimate, "estimate", 4),
            float(rest_gyro_dps),
            float(rest_accel_g),
            None if largest_abs_dps is None else _float_array(largest_abs_dps, "largest_abs_dps", 1),
            None if full_scale_dps is None else float(full_scale_dps),
        )
    )


def score_rest_drift(
    t: Any,
    gyro_dps: Any,
    accel_g: Any,
    heading_deg: Any,
    rest_gyro_dps: float = 0.3,
    rest_accel_g: float = 0.01,
) -> dict[str, Any]:
    """The heading's drift through the rests, as ``raig score --measure rest-drift`` computes
    it: inside a rest the true heading does not change, so what ``heading_deg`` (per sample,
    deg; NaN where there is no estimate) does there is error. The rests are found as in
    :func:`score_gravity` from ``gyro_dps`` and ``accel_g`` (samples, 3). Returns ``rests``,
    ``per_rest`` (each start, end and change, s, s, deg), ``drift_deg`` (the changes summed),
    ``abs_drift_deg`` and ``final_heading_deg``."""
    return json.loads(
        _raig.score_rest_drift_json(
            _float_array(t, "t", 1),
            _rows(gyro_dps, "gyro_dps", 3),
            _rows(accel_g, "accel_g", 3),
            _float_array(heading_deg, "heading_deg", 1),
            float(rest_gyro_dps),
            float(rest_accel_g),
        )
    )


def score_heading(estimate_deg: Any, truth_deg: Any) -> dict[str, Any]:
    """An unwrapped heading against a truth heading (both deg, each relative to the first
    sample finite in both), as ``raig score --measure heading``: ``samples``,
    ``mean_abs_deg``, ``rmse_deg``, ``final_deg``."""
    return json.loads(
        _raig.score_heading_json(
            _float_array(estimate_deg, "estimate_deg", 1), _float_array(truth_deg, "truth_deg", 1)
        )
    )


def simulate(
    preset: str = "paper-servo",
    duration: str | float | None = "2h",
    seed: int | None = 1,
    gyros: int | None = 10,
    config: Any = None,
) -> dict[str, Any]:
    """Simulate the paper's testbed (``raig simulate``).

    ``duration`` is ``"2h"``, ``"10min"``, ``"30s"`` or seconds; ``None`` keeps the preset's.
    Returns ``t_s`` (frames,), ``rates_dps`` (frames, gyros), ``truth_rate_dps`` and
    ``truth_heading_deg`` (frames,) or None, ``gyro_names``, ``source`` and ``config_toml``
    (the full simulator config that ran, for ``raig simulate --config``).
    """
    if isinstance(duration, (int, float)) and not isinstance(duration, bool):
        duration = f"{float(duration)!r}s"
    text = None
    if config is not None:
        text, _ = _config_args(config)
    return _raig.simulate_native(preset, text, duration, seed, gyros)


def body_axes(
    block: Any,
    array: str | os.PathLike[str],
    columns: Sequence[str] | None = None,
    axes: str = "xyz",
) -> dict[str, dict[str, Any]]:
    """Body axes of an array of mounted IMUs (``raig filter --array``'s reading).

    ``block`` is (frames, columns) of raw readings, or a pandas DataFrame (its column names
    are used); ``columns`` names block's columns otherwise. ``array`` is an array file's path,
    or its TOML text. Returns, per axis in ``axes`` (``"z"``, ``"xyz"``...), ``rates_dps``
    (frames, IMUs: each IMU's readings scaled and rotated into the body frame) and
    ``gyro_names`` (the IMUs that give the axis), ready for :func:`filter` or
    :class:`Filter`.
    """
    if columns is None and hasattr(block, "columns") and hasattr(block, "to_numpy"):
        columns = [str(c) for c in block.columns]
        block = block.to_numpy(dtype=np.float64)
    if columns is None:
        raise ValueError("columns: name block's columns (or pass a pandas DataFrame)")
    rates = _float_array(block, "block", 2)
    return _raig.body_axes_native(rates, list(columns), _array_text(array), axes)


def read_bag(
    path: str | os.PathLike[str],
    array: str | os.PathLike[str],
    axes: str = "xyz",
) -> dict[str, dict[str, Any]]:
    """Body axes of an array read from a ROS 2 bag (MCAP; ``raig filter bag.mcap --array``'s
    reading).

    ``array`` is an array file's path or TOML text whose IMUs name their
    ``sensor_msgs/msg/Imu`` topics (``topic = "/imu0/data_raw"``); the frames are the first
    IMU topic's stamps, each other topic's message nearest in stamp within half its nominal
    period joining them. Returns what :func:`body_axes` returns, per axis in ``axes``:
    ``rates_dps`` (frames, IMUs) and ``gyro_names``, with ``t_s`` (seconds after the first
    frame's stamp) and ``start_stamp_ns`` (that stamp). A bad bag raises ValueError naming the
    topic and message.
    """
    return _raig.read_bag_native(os.fspath(path), _array_text(array), axes)


def _array_text(array: str | os.PathLike[str]) -> str:
    """An array file's TOML text: ``array`` itself when it holds a newline, else its file."""
    text = str(array)
    if "\n" not in text:
        try:
            with open(array, encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            raise ValueError(f"array: cannot read {array}: {e.strerror}") from None
    return text


def specific_force(
    block: Any,
    array: str | os.PathLike[str],
    columns: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The accelerometers of an array of mounted IMUs, in the body frame.

    ``block``, ``columns`` and ``array`` are as for :func:`body_axes`; the array file declares
    each IMU's ``accel`` columns and ``accel_scale`` (file units to m/s^2), mounted as its gyro.
    Returns ``imus`` (the IMUs with an accelerometer), ``per_imu_mps2`` (IMUs, frames, 3: each
    IMU's specific force rotated into the body frame) and ``mean_mps2`` (frames, 3: their
    mean, no lever-arm terms), as ``raig score --array`` reads them.
    """
    if columns is None and hasattr(block, "columns") and hasattr(block, "to_numpy"):
        columns = [str(c) for c in block.columns]
        block = block.to_numpy(dtype=np.float64)
    if columns is None:
        raise ValueError("columns: name block's columns (or pass a pandas DataFrame)")
    values = _float_array(block, "block", 2)
    return _raig.specific_force_native(values, list(columns), _array_text(array))


def run_experiment(
    path: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    quick: bool = False,
    threads: int = 0,
) -> Any:
    """Run an experiment file (``raig experiment FILE -o OUT``) and return its summary.

    Writes ``results.csv``, ``summary.csv``, ``summary.json``, figures and ``REPORT.md`` into
    ``out`` (a new temporary folder when None). Returns a ``pandas.DataFrame`` of the summary
    (one row per filter and n) when pandas is installed, else a list of dicts; either way the
    claims, figures and output folder are in its ``attrs`` (DataFrame) or a dict under
    ``"claims"`` (``run_experiment(...)`` returns ``{"summary": [...], "claims": [...], ...}``
    without pandas).
    """
    if not HAS_LAB:
        raise RuntimeError(
            "run_experiment needs the package's lab part: this raig was built without the "
            "`lab` feature (pip install ./raig-py builds it by default)"
        )
    out_dir = tempfile.mkdtemp(prefix="raig-experiment-") if out is None else os.fspath(out)
    result = json.loads(
        _raig.run_experiment_json(os.fspath(path), out_dir, bool(quick), int(threads))
    )
    result["out"] = out_dir
    try:
        import pandas as pd
    except ImportError:
        return result
    frame = pd.DataFrame(result["summary"])
    frame.attrs.update({k: v for k, v in result.items() if k != "summary"})
    return frame


def train_motion(
    truth_rate_dps: Any,
    sample_period_s: float,
    output: Any = None,
    *,
    bin_dps: float = 1.0,
    kernel_dps: float = 2.0,
    exact_zero: bool = True,
) -> dict[str, Any]:
    """Train a learned motion model (``raig train-motion``) from a truth rate, deg/s, one value
    per frame ``sample_period_s`` apart: the transition histogram in coarse bins of ``bin_dps``
    regularised by a Gaussian kernel of ``kernel_dps``, with an exact-zero component unless
    ``exact_zero=False``. Returns the model (the JSON file's dict); with ``output`` (a path)
    also writes it there, for ``motion="learned:PATH"``. The model keeps its sample period: a
    filter at another period refuses it, naming both."""
    truth = _float_array(truth_rate_dps, "truth_rate_dps", 1)
    text = _raig.train_motion_json(
        truth, float(sample_period_s), float(bin_dps), float(kernel_dps), bool(exact_zero),
        "numpy array",
    )
    if output is not None:
        Path(output).write_text(text)
    return json.loads(text)


def filter_names() -> dict[str, str]:
    """The filter names :func:`filter` and :class:`Filter` accept, with one line on each."""
    return dict(_raig.filter_names())


def filter_config(name: str) -> str:
    """A named filter's full config as TOML with every default (``raig config NAME``)."""
    return _raig.filter_config_toml(name)
