"""Recordings through Python: every format, the numpy round trip of `from_arrays`, views
without copies."""

import numpy as np
import pytest

import axlediag
from conftest import DATA, FORMATS, assert_same, load_json

# The readers and the peers decode the same binary numbers (tests/formats.rs's tolerance).
PEER_REL_TOL = 1e-12


def peer_channels(expected_file, name):
    """Channel name → the peer's values (npTDMS, pyuff, asammdf) of fixture `name`."""
    f = load_json(FORMATS / expected_file)["files"][name]
    groups = f.get("groups", [{"channels": f.get("channels", [])}])
    return {
        c["name"]: np.array(c["values"], dtype=float)
        for g in groups
        for c in g["channels"]
        if c.get("numeric", True) and "values" in c
    }


@pytest.mark.parametrize(
    "name,expected",
    [
        ("tdms_contiguous.tdms", "expected.json"),
        ("tdms_interleaved.tdms", "expected.json"),
        ("uff_ascii.uff", "expected.json"),
        ("uff_binary.uff", "expected.json"),
        ("mdf4_plain.mf4", "expected_mdf4.json"),
        ("mdf4_deflate.mf4", "expected_mdf4.json"),
    ],
)
def test_every_format_reads_the_peers_values(name, expected):
    rec = axlediag.read_recording(FORMATS / name)
    peer = peer_channels(expected, name)
    assert len(rec) > 0
    for ch in rec:
        x = rec[ch]
        assert x.dtype == np.float64 and x.shape == (rec.frames,)
        want = peer[ch]
        np.testing.assert_allclose(x, want, rtol=PEER_REL_TOL, atol=1e-300, err_msg=f"{name} {ch}")


def test_bundled_wav_and_csv_have_the_paper_bench_channels():
    wav = axlediag.read_recording(DATA / "light_2304rpm_153nm_dcf.wav")
    csv = axlediag.read_recording(DATA / "moderate_1311rpm_284nm_b025_dcf.csv")
    for rec in (wav, csv):
        assert len(rec) == 11
        assert rec.kinds.count("acceleration") == 3 and rec.kinds.count("tacho") == 1
        assert rec.sample_rate_hz > 0 and rec.duration_s == pytest.approx(rec.frames / rec.sample_rate_hz)
        assert not rec.layout_assumed and rec.layout.startswith("sidecar")
        assert rec.units[rec.names.index("acc_pinion")] == "m/s^2"
    assert wav.axle_serial == "AX-0001"
    assert {s["name"] for s in wav.specs} == set(wav.names)
    assert wav.metadata["axle_serial"] == "AX-0001"


def test_channels_are_read_only_views_of_one_buffer():
    rec = axlediag.read_recording(DATA / "light_2304rpm_153nm_dcf.wav")
    a, b = rec["acc_pinion"], rec.channels["acc_pinion"]
    # Two looks at one channel share its memory: no copy is made per access.
    assert np.shares_memory(a, b)
    assert a.base is rec
    assert not a.flags.writeable
    with pytest.raises(ValueError):
        a[0] = 1.0


def test_from_arrays_round_trips_numpy_arrays():
    rng = np.random.default_rng(7)
    rate_hz = 4000.0
    t = np.arange(8000) / rate_hz
    arrays = {
        "acc_pinion": rng.standard_normal(t.size),
        "torque_in": np.full(t.size, 153.0),
        # Integers and float32 are accepted and become float64.
        "mic_1": (rng.standard_normal(t.size) * 0.1).astype(np.float32),
        "tacho": np.where((2304 / 60 * t) % 1 < 0.25, 5, 0).astype(np.int16),
    }
    rec = axlediag.Recording.from_arrays(
        arrays,
        rate_hz,
        kinds={"torque_in": "torque", "mic_1": "sound", "tacho": "tacho"},
        pulses_per_rev={"tacho": 1},
        axle_serial="AX-9",
    )
    assert rec.names == list(arrays)
    assert rec.kinds == ["acceleration", "torque", "sound", "tacho"]
    assert rec.units == ["m/s^2", "N*m", "Pa", "V"]
    assert rec.sample_rate_hz == rate_hz and rec.frames == t.size and rec.axle_serial == "AX-9"
    for name, x in arrays.items():
        np.testing.assert_array_equal(rec[name], x.astype(np.float64))
        assert rec[name].dtype == np.float64
    # A strided (non-contiguous) input is taken element by element.
    strided = axlediag.Recording.from_arrays({"acc": np.arange(20.0)[::2]}, 1000.0)
    np.testing.assert_array_equal(strided["acc"], np.arange(0.0, 20.0, 2.0))
    # The recording owns a copy: changing the caller's array later changes nothing.
    arrays["acc_pinion"][0] = 1e9
    assert rec["acc_pinion"][0] != 1e9


def test_from_arrays_recording_analyses_as_the_same_data_read_from_a_file():
    file_rec = axlediag.read_recording(DATA / "light_2304rpm_153nm_dcf.wav")
    spec = {s["name"]: s for s in file_rec.specs}
    rec = axlediag.Recording.from_arrays(
        {n: np.array(file_rec[n]) for n in file_rec},
        file_rec.sample_rate_hz,
        kinds=dict(zip(file_rec.names, file_rec.kinds)),
        units=dict(zip(file_rec.names, file_rec.units)),
        pulses_per_rev={n: s["pulses_per_rev"] for n, s in spec.items() if s["pulses_per_rev"]},
    )
    a = axlediag.analyze(file_rec).to_dict()
    b = axlediag.analyze(rec).to_dict()
    assert_same(b, a)
