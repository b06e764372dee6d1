"""Drive-axle hypoid gear vibration diagnosis, from Python, with numpy arrays.

The library behind the ``axlediag`` command line: every value comes from the same Rust code,
so a number read here equals the one in the command's JSON files.

- :func:`read_recording` — a bench recording (WAV, CSV, CSV.GZ, NI TDMS, UFF58, ASAM MDF4) with
  its channel map, as a :class:`Recording` (channels as read-only ``float64`` arrays, SI units);
  :meth:`Recording.from_arrays` for samples already in memory.
- :func:`analyze` — its features (:class:`Features`: features.json's keys, plus the spectra and
  order spectra as arrays).
- :func:`simulate` — the nonlinear hypoid-gear model's time history and steady-state
  descriptors (regime, Poincaré points, largest Lyapunov exponent).
- :func:`synth` — the virtual bench: an 11-channel recording from the model, with its truth.
- :func:`diagnose` — wear class and backlash of a recording against signature libraries.
- :func:`identify` — an axle's own model from its calibration recording.

Conventions: SI units (m, s, N, N·m, m/s², Pa, rad/s); speeds in rpm; orders relative to the
pinion (input) shaft; spectra one-sided peak amplitudes (a sine of amplitude A reads A).
Library errors raise ``OSError`` (a file could not be read or written) or ``ValueError``
(anything else), with the library's message. Long calls release the GIL.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from typing import Any, Optional, Union

import numpy as np

from . import _axlediag
from ._axlediag import Recording, __version__

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "Features",
    "Recording",
    "__version__",
    "analyze",
    "diagnose",
    "identify",
    "read_recording",
    "simulate",
    "synth",
]


class Features(Mapping):
    """The features of one recording: a read-only mapping with the keys of the ``features``
    object of ``axlediag analyze``'s features.json (``operating_point``, ``channels``,
    ``kinematics``, ``sample_rate_hz``, …), plus the analysis' arrays as attributes.

    Attributes:
        blocks: per-block rows (``index``, ``t_start_s``, ``meshing_cycles``, ``features``),
            blocks.csv's content.
        spectrum_freq_hz: bin frequencies of the spectra, Hz.
        spectra: channel name → mean amplitude spectrum (one-sided, peak, Hann), channel unit.
        spectrum_units: channel name → unit of its spectrum.
        order_spectra: channel name → ``{"order": orders re pinion, "amplitude": channel unit}``.
        speed_profile_t_s, speed_profile_rpm: pinion speed over time (one point per revolution,
            or per block when the speed is estimated), s and rpm.
        run_up: order cuts and Campbell maps of a speed sweep (order_cuts.csv), else ``None``.
        spectrum_frame_len: frame length of the spectra, samples.
    """

    __slots__ = (
        "_features",
        "blocks",
        "spectrum_freq_hz",
        "spectra",
        "spectrum_units",
        "order_spectra",
        "speed_profile_t_s",
        "speed_profile_rpm",
        "run_up",
        "spectrum_frame_len",
    )

    def __init__(self, analysis: dict) -> None:
        self._features: dict = analysis["features"]
        self.blocks: list = analysis["blocks"]
        self.spectrum_freq_hz: np.ndarray = analysis["spectrum_freq_hz"]
        self.spectra: dict = analysis["spectra"]
        self.spectrum_units: dict = analysis["spectrum_units"]
        self.order_spectra: dict = analysis["order_spectra"]
        self.speed_profile_t_s: np.ndarray = analysis["speed_profile_t_s"]
        self.speed_profile_rpm: np.ndarray = analysis["speed_profile_rpm"]
        self.run_up: Optional[dict] = analysis["run_up"]
        self.spectrum_frame_len: int = analysis["spectrum_frame_len"]

    def __getitem__(self, key: str) -> Any:
        return self._features[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._features)

    def __len__(self) -> int:
        return len(self._features)

    def channel(self, name: str) -> dict:
        """The features of channel ``name`` (an entry of ``self["channels"]``)."""
        for c in self._features["channels"]:
            if c["channel"] == name:
                return c
        names = ", ".join(c["channel"] for c in self._features["channels"])
        raise KeyError(f"no features of channel `{name}`; there are {names}")

    def to_dict(self) -> dict:
        """The features as a plain dict (features.json's ``features`` object)."""
        return self._features

    def __repr__(self) -> str:
        op = self._features["operating_point"]
        return (
            f"Features({len(self._features['channels'])} channels, "
            f"{op['speed_rpm_mean']:.1f} rpm, {len(self.blocks)} blocks)"
        )


def analyze(
    rec: Recording,
    model: Optional[PathLike] = None,
    pinion_teeth: Optional[int] = None,
    gear_teeth: Optional[int] = None,
    pulses_per_rev: Optional[int] = None,
    speed_rpm: Optional[float] = None,
    block_s: float = 10.0,
    hop_s: Optional[float] = None,
) -> Features:
    """Computes a recording's features, block by block, as ``axlediag analyze`` does.

    Args:
        rec: the recording.
        model: gear model file (TOML) for the teeth counts; ``None``: the bundled
            ``hypoid-9x43.toml`` (Z1 = 9, Z2 = 43).
        pinion_teeth: pinion teeth Z1 (overrides the model; without a model, Z2 is then
            unknown unless ``gear_teeth`` is given).
        gear_teeth: gear teeth Z2 (overrides the model).
        pulses_per_rev: tacho pulses per revolution (overrides the channel map).
        speed_rpm: pinion speed hint, rpm, for recordings without a tacho (refined from the
            mesh family, ±20 %).
        block_s: block length, s.
        hop_s: hop between blocks, s (default: ``block_s``).

    Returns:
        :class:`Features`.

    Raises:
        ValueError: bad arguments, or an analysis that cannot run (no speed source, too short).
    """
    return Features(
        _axlediag.analyze(
            rec, model, pinion_teeth, gear_teeth, pulses_per_rev, speed_rpm, block_s, hop_s
        )
    )


def read_recording(
    path: PathLike, channels: Optional[PathLike] = None, rate_hz: Optional[float] = None
) -> Recording:
    """Reads a whole recording (``.wav``, ``.csv``, ``.csv.gz``, ``.tdms``,
    ``.uff``/``.unv``/``.uf``, ``.mf4``/``.mdf``) into physical units.

    Args:
        path: the recording.
        channels: channel map (TOML) instead of the sidecar ``<stem>.toml``.
        rate_hz: sample rate, Hz, for a CSV without a ``time_s`` column (checked otherwise).

    Raises:
        OSError: the file cannot be opened or read.
        ValueError: its contents or its channel map are invalid (the message names the file,
            the channel and the values).
    """
    return _axlediag.read_recording(path, channels, rate_hz)


def simulate(
    model: Optional[PathLike] = None,
    speed_rpm: float = 1311.0,
    torque_nm: float = 284.0,
    backlash_mm: Optional[float] = None,
    duration_s: float = 1.0,
    cycle: str = "constant",
    transient_s: Optional[float] = None,
    decimate: int = 1,
    lyapunov: bool = True,
    error_profile: Optional[str] = None,
) -> dict[str, Any]:
    """Runs the nonlinear hypoid-gear model, as ``axlediag simulate`` does.

    Args:
        model: gear model file (TOML); ``None``: the bundled ``hypoid-9x43.toml``.
        speed_rpm: pinion speed, rpm.
        torque_nm: input (pinion) torque, N·m; the drive level of a cycle.
        backlash_mm: total backlash b, mm (overrides the model file).
        duration_s: simulated time, s.
        cycle: ``constant``, ``drive-coast-float``, ``drive-float``, ``drive-coast``,
            ``run-up`` or ``calibration``.
        transient_s: time skipped before the descriptors, s (default: half the run).
        decimate: keep every ``decimate``-th step, anti-alias filtered (1: every step, 5 µs).
        lyapunov: compute the largest Lyapunov exponent (doubles the cost).
        error_profile: a composite error profile of the model file (e.g. ``worn``).

    Returns:
        timeseries.csv's columns as arrays — ``t_s`` s, ``theta_p_rad``, ``thetadot_p_rad_s``,
        ``theta_g_rad``, ``thetadot_g_rad_s``, ``x_m`` (dynamic transmission error, m),
        ``xdot_m_s``, ``xddot_m_s2``, ``force_n`` N, ``contact`` (int8: 1 drive, 0 separated,
        −1 back flank), ``torque_in_nm`` N·m — with ``sample_rate_hz``, and summary.json's keys:
        ``model``, ``operating_point``, ``duration_s``, ``transient_s``, ``mesh_hz``,
        ``equivalent_mass_kg``, ``mesh_natural_hz``, ``max_stable_step_us``, ``descriptors``
        (``regime``, ``regime_label``, ``poincare`` as an (n, 2) array of x m, ẋ m/s,
        ``lyapunov_per_s`` 1/s or None, ``separated_fraction``, ``back_flank_fraction``, …).

    Raises:
        ValueError: bad arguments, a model file out of range, a diverging integration.
        OSError: the model file cannot be read.
    """
    return _axlediag.simulate(
        model, speed_rpm, torque_nm, backlash_mm, duration_s, cycle, transient_s, decimate,
        lyapunov, error_profile
    )


def synth(
    speed_rpm: float = 2304.0,
    torque_nm: float = 153.0,
    cycle: str = "drive-coast-float",
    duration_s: Optional[float] = None,
    wear: Optional[str] = None,
    backlash_mm: Optional[float] = None,
    seed: int = 7,
    rate_hz: float = 4000.0,
    drift_percent: float = 0.0,
    drift_period_s: float = 4.0,
    noise_scale: float = 1.0,
    torque_ripple_beta: Optional[float] = None,
    model: Optional[PathLike] = None,
    housing: Optional[PathLike] = None,
    wear_model: Optional[PathLike] = None,
) -> tuple[Recording, dict[str, Any]]:
    """The virtual bench: an 11-channel bench recording from the gear model, as
    ``axlediag synth`` makes one (float samples, not quantized to a 16-bit file).

    Args:
        speed_rpm: nominal pinion speed, rpm.
        torque_nm: drive input torque, N·m (coast −0.4×, float 0).
        cycle: test cycle (see :func:`simulate`).
        duration_s: length, s (default 10; run-up 22; calibration 36).
        wear: wear class ``light`` | ``moderate`` | ``severe`` (its representative level;
            with ``backlash_mm``, that backlash); neither: moderate.
        backlash_mm: total backlash, mm.
        seed: seed of every random draw.
        rate_hz: output sample rate, Hz.
        drift_percent: slow speed drift amplitude, % of the nominal speed.
        drift_period_s: speed drift period, s.
        noise_scale: factor on every sensor noise level.
        torque_ripple_beta: input torque ripple β at 2× shaft speed (default: the housing's).
        model, housing, wear_model: model files (default: the bundled ones).

    Returns:
        ``(recording, truth)``: the recording, and truth.json's content (config, wear level,
        backlash_mm, phases with contact statistics, channel scaling, model, housing).
    """
    return _axlediag.synth(
        speed_rpm, torque_nm, cycle, duration_s, wear, backlash_mm, seed, rate_hz, drift_percent,
        drift_period_s, noise_scale, torque_ripple_beta, model, housing, wear_model
    )


def diagnose(
    rec: Recording,
    axle: Optional[PathLike] = None,
    model: Optional[PathLike] = None,
    housing: Optional[PathLike] = None,
    wear_model: Optional[PathLike] = None,
    signatures: Optional[PathLike] = None,
    cache_dir: Optional[PathLike] = None,
    cache: bool = True,
) -> dict[str, Any]:
    """Diagnoses a recording against signature libraries of the model at its own operating
    point and sample rate, as ``axlediag diagnose`` does.

    Args:
        rec: the recording (with a torque channel; a tacho or a mesh family for the speed).
        axle: the axle's identified model (:func:`identify` writes it); ``None``: the
            population's libraries.
        model, housing, wear_model, signatures: model files (default: the bundled ones).
        cache_dir: signature-library cache (default: ``$AXLEDIAG_CACHE``, else the user's cache
            folder, shared with the command line).
        cache: ``False`` builds every library anew and stores nothing.

    Returns:
        diagnosis.json's ``diagnosis`` object: ``verdict`` (``class`` — None when the recording
        cannot resolve it —, ``most_likely_class``, ``class_probability`` [light, moderate,
        severe], ``backlash_mm`` and ``backlash_interval_mm``, ``bound``,
        ``possible_classes``, ``summary``, ``advice``, ``fit``), ``speed_rpm``, ``segments``,
        ``posterior`` over ``grid_backlash_mm``, ``observability``, ``library_key``,
        ``library_cache``, … (docs/diagnose.md).

    Raises:
        ValueError: a recording without torque or speed source, a model file out of range.
    """
    return _axlediag.diagnose(rec, axle, model, housing, wear_model, signatures, cache_dir, cache)


def identify(
    rec: Recording,
    backlash_mm: Optional[float] = None,
    out: Optional[PathLike] = None,
    model: Optional[PathLike] = None,
    housing: Optional[PathLike] = None,
    wear_model: Optional[PathLike] = None,
    signatures: Optional[PathLike] = None,
) -> dict[str, Any]:
    """Identifies an axle's own model from its calibration recording (run-up, reversals,
    float), as ``axlediag identify`` does.

    Args:
        rec: the calibration recording (``synth(cycle="calibration")`` makes one).
        backlash_mm: total backlash measured at assembly, mm (default: the light class's
            middle level).
        out: axle model file (TOML) to write, for ``diagnose(axle=out)``.
        model, housing, wear_model, signatures: model files (default: the bundled ones).

    Returns:
        The axle model: serial, run-up range, identified parameters with σ and library draw
        ranges, fit residuals.
    """
    return _axlediag.identify(rec, backlash_mm, out, model, housing, wear_model, signatures)
