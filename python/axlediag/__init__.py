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
from ._axlediag import (
    Recording,
    __version__,
    diagnose,
    identify,
    read_recording,
    simulate,
    synth,
)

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
