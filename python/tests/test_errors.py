"""Library errors raise OSError (files) or ValueError (values) with the library's message."""

import numpy as np
import pytest

import axlediag
from conftest import DATA


def test_missing_file_is_an_os_error_naming_it(tmp_path):
    path = tmp_path / "nope.wav"
    with pytest.raises(OSError, match="nope.wav"):
        axlediag.read_recording(path)


def test_directory_is_an_os_error(tmp_path):
    folder = tmp_path / "run.wav"
    folder.mkdir()
    with pytest.raises(OSError, match="run.wav: the recording is a directory, expected a regular file"):
        axlediag.read_recording(folder)


def test_corrupt_wav_is_a_value_error_naming_the_file(tmp_path):
    path = tmp_path / "bad.wav"
    path.write_bytes(b"RIFF\x10\x00\x00\x00WAVEjunkjunkjunk")
    with pytest.raises(ValueError, match="bad.wav"):
        axlediag.read_recording(path)


def test_bad_rate_names_the_argument_and_the_range():
    with pytest.raises(ValueError, match=r"invalid rate_hz = 5: expected 100 ≤ rate_hz ≤ 1000000 Hz"):
        axlediag.Recording.from_arrays({"acc": np.zeros(10)}, 5.0)


def test_unequal_lengths_name_the_channel():
    with pytest.raises(ValueError, match=r'arrays\["b"\] = 9 samples: expected as many samples as `a` \(10\)'):
        axlediag.Recording.from_arrays({"a": np.zeros(10), "b": np.zeros(9)}, 1000.0)


def test_tacho_without_pulses_is_the_channel_map_error():
    with pytest.raises(ValueError, match="tacho channel `tach` needs pulses_per_rev"):
        axlediag.Recording.from_arrays({"tach": np.zeros(10)}, 1000.0, kinds={"tach": "tacho"})


def test_unknown_kind_lists_the_kinds():
    with pytest.raises(ValueError, match="acceleration, torque, sound or tacho"):
        axlediag.Recording.from_arrays({"a": np.zeros(10)}, 1000.0, kinds={"a": "strain"})


def test_unknown_channel_is_a_key_error():
    rec = axlediag.Recording.from_arrays({"a": np.zeros(10)}, 1000.0)
    with pytest.raises(KeyError, match="no channel `b`; the recording has a"):
        rec["b"]


def test_bad_teeth_are_a_value_error():
    rec = axlediag.read_recording(DATA / "light_2304rpm_153nm_dcf.wav")
    with pytest.raises(ValueError, match="invalid pinion_teeth = 1"):
        axlediag.analyze(rec, pinion_teeth=1)


def test_recording_without_speed_source_says_so():
    rec = axlediag.Recording.from_arrays({"acc": np.random.default_rng(1).standard_normal(40000)}, 4000.0)
    with pytest.raises(ValueError, match="speed"):
        axlediag.analyze(rec)


def test_simulate_arguments_are_checked_by_the_library():
    with pytest.raises(ValueError, match=r"invalid speed_rpm = -5: expected 0 < speed_rpm ≤ 20000 rpm"):
        axlediag.simulate(speed_rpm=-5, duration_s=0.01)
    with pytest.raises(ValueError, match="invalid cycle"):
        axlediag.simulate(cycle="sprint", duration_s=0.01)
    with pytest.raises(OSError, match="missing.toml"):
        axlediag.simulate(model="missing.toml", duration_s=0.01)


def test_bad_backlash_names_the_model_parameter():
    with pytest.raises(ValueError, match="backlash"):
        axlediag.simulate(backlash_mm=-1.0, duration_s=0.01)
