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
        kinds: Optional[dict[str, str]] = None,
        units: Optional[dict[str, str]] = None,
        pulses_per_rev: Optional[dict[str, int]] = None,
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
        """File read (``<arrays>`` for ``from_arrays``, empty for ``synth``'s recordings)."""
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
    """The extension's `read_recording`; documented at ``axlediag.read_recording``."""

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
    """The extension's `simulate`; documented at ``axlediag.simulate``."""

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
    """The extension's `synth`; documented at ``axlediag.synth``."""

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
    """The extension's `diagnose`; documented at ``axlediag.diagnose``."""

def identify(
    rec: Recording,
    backlash_mm: Optional[float] = None,
    out: Optional[_Path] = None,
    model: Optional[_Path] = None,
    housing: Optional[_Path] = None,
    wear_model: Optional[_Path] = None,
    signatures: Optional[_Path] = None,
) -> dict[str, Any]:
    """The extension's `identify`; documented at ``axlediag.identify``."""
