"""Type stubs of the extension module ``axlediag._axlediag`` (the Rust library's bindings).

Units: SI (m, s, N, N·m, m/s², Pa, rad/s); speeds in rpm; backlash in mm where the name says so.
"""

import os
from collections.abc import Iterator, Mapping
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, os.PathLike[str]]
_F64 = npt.NDArray[np.float64]

__version__: str

class Recording:
    """A multi-channel recording with uniform sampling, in physical units (m/s², N·m, Pa, V).

    Immutable: channels are read-only ``float64`` views of the library's own buffers (no copy).
    ``rec["acc_pinion"]`` gives one channel, ``rec.channels`` all of them by name.
    """

    @staticmethod
    def from_arrays(
        arrays: Mapping[str, npt.ArrayLike],
        rate_hz: float,
        kinds: Optional[Mapping[str, str]] = None,
        units: Optional[Mapping[str, str]] = None,
        pulses_per_rev: Optional[Mapping[str, int]] = None,
        axle_serial: Optional[str] = None,
        start_time: Optional[str] = None,
    ) -> Recording:
        """A recording from samples already in memory (copied once into the recording).

        Args:
            arrays: channel name → 1-D samples in physical units, all of one length, in order.
            rate_hz: sample rate, Hz (100 Hz to 1 MHz).
            kinds: channel name → ``acceleration`` | ``torque`` | ``sound`` | ``tacho``;
                unnamed channels are accelerometers.
            units: channel name → unit; default per kind ``m/s^2``, ``N*m``, ``Pa``, ``V``.
            pulses_per_rev: channel name → tacho pulses per revolution (required for tachos).
            axle_serial: serial number of the axle under test.
            start_time: RFC 3339 start time, e.g. ``2024-05-01T08:30:00Z``.

        Raises:
            ValueError: a bad rate, unequal lengths, an unknown kind, a tacho without pulses
                per revolution, a duplicate or reserved name.
        """
    @property
    def sample_rate_hz(self) -> float:
        """Sample rate, Hz."""
    @property
    def frames(self) -> int:
        """Samples per channel."""
    @property
    def duration_s(self) -> float:
        """Duration, s."""
    @property
    def names(self) -> list[str]:
        """Channel names, in file order."""
    @property
    def kinds(self) -> list[str]:
        """Channel kinds (``acceleration``, ``torque``, ``sound``, ``tacho``), in file order."""
    @property
    def units(self) -> list[str]:
        """Physical units of the channels, in file order."""
    @property
    def source(self) -> str:
        """File read (``<arrays>`` or ``<synth>`` for recordings built in memory)."""
    @property
    def start_time(self) -> Optional[str]:
        """Start time, RFC 3339, if known."""
    @property
    def axle_serial(self) -> Optional[str]:
        """Serial number of the axle under test, if known."""
    @property
    def layout(self) -> str:
        """Where the channel layout came from (sidecar, channel map or what was assumed)."""
    @property
    def layout_assumed(self) -> bool:
        """True when the layout was guessed rather than read from a channel map."""
    @property
    def specs(self) -> list[dict[str, Any]]:
        """Each channel's description: name, kind, unit, sensitivity, full_scale, position,
        pulses_per_rev, shaft, role."""
    @property
    def metadata(self) -> dict[str, Any]:
        """The channel map (what a sidecar TOML holds): channels, sample_rate_hz, start_time,
        axle_serial."""
    @property
    def channels(self) -> dict[str, _F64]:
        """Channel name → read-only samples (physical units)."""
    def keys(self) -> list[str]:
        """Channel names."""
    def __getitem__(self, name: str) -> _F64: ...
    def __contains__(self, name: str) -> bool: ...
    def __len__(self) -> int: ...
    def __iter__(self) -> Iterator[str]: ...

def read_recording(
    path: _Path, channels: Optional[_Path] = None, rate_hz: Optional[float] = None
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

def analyze(
    rec: Recording,
    model: Optional[_Path] = None,
    pinion_teeth: Optional[int] = None,
    gear_teeth: Optional[int] = None,
    pulses_per_rev: Optional[int] = None,
    speed_rpm: Optional[float] = None,
    block_s: float = 10.0,
    hop_s: Optional[float] = None,
) -> dict[str, Any]:
    """The raw analysis dict behind ``axlediag.analyze`` (which wraps it in ``Features``)."""

def _analyze_rust_seconds(rec: Recording, repeats: int) -> list[float]:
    """Seconds of each of ``repeats`` library calls of the analysis with ``analyze``'s
    defaults, timed inside Rust: the reference for the bindings' overhead."""

def simulate(
    model: Optional[_Path] = None,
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
    model: Optional[_Path] = None,
    housing: Optional[_Path] = None,
    wear_model: Optional[_Path] = None,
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

def diagnose(
    rec: Recording,
    axle: Optional[_Path] = None,
    model: Optional[_Path] = None,
    housing: Optional[_Path] = None,
    wear_model: Optional[_Path] = None,
    signatures: Optional[_Path] = None,
    cache_dir: Optional[_Path] = None,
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
        diagnosis.json's ``diagnosis`` object: ``class`` (or None when unresolved),
        ``class_probabilities``, ``backlash_mm``, ``backlash_interval_mm``, ``bound``,
        ``segments``, ``fit``, evidence, … (docs/diagnose.md).
    """

def identify(
    rec: Recording,
    backlash_mm: Optional[float] = None,
    out: Optional[_Path] = None,
    model: Optional[_Path] = None,
    housing: Optional[_Path] = None,
    wear_model: Optional[_Path] = None,
    signatures: Optional[_Path] = None,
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
