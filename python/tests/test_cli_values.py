"""Values through Python equal the command line's JSON files for the bundled data."""

import csv

import numpy as np
import pytest

import axlediag
from conftest import DATA, MODELS, REPO, assert_same, load_json

# One recording of each bundled file type: a 16-bit WAV with a tacho, and a CSV.
RECORDINGS = ["light_2304rpm_153nm_dcf.wav", "moderate_1311rpm_284nm_b025_dcf.csv"]


@pytest.mark.parametrize("name", RECORDINGS)
def test_analyze_equals_features_json(cli, tmp_path, name):
    path = DATA / name
    cli("analyze", path, "--no-plots", "--out", tmp_path)
    want = load_json(tmp_path / "features.json")
    feats = axlediag.analyze(axlediag.read_recording(path))
    assert_same(feats.to_dict(), want["features"])
    assert len(feats.blocks) == want["blocks"]
    # spectrum.csv holds the same mean spectra.
    with open(tmp_path / "spectrum.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(feats.spectrum_freq_hz, body[:, 0], rtol=1e-9)
    for j, col in enumerate(header[1:], start=1):
        channel = col.split(" ")[0].split("[")[0]
        if channel in feats.spectra:
            np.testing.assert_allclose(
                feats.spectra[channel], body[:, j], rtol=1e-6, atol=1e-12 * body[:, j].max()
            )


def test_simulate_equals_summary_and_timeseries(cli, tmp_path):
    model = MODELS / "hypoid-9x43.toml"
    cli(
        "simulate", "--model", model, "--speed-rpm", "2304", "--torque-nm", "153",
        "--backlash-mm", "0.2", "--duration-s", "0.2", "--sample-rate-hz", "0", "--out", tmp_path,
    )
    run = axlediag.simulate(
        model=model, speed_rpm=2304, torque_nm=153, backlash_mm=0.2, duration_s=0.2
    )
    want = load_json(tmp_path / "summary.json")
    got = {k: run[k] for k in want}
    assert_same(got, want)
    assert run["descriptors"]["lyapunov_per_s"] is not None
    table = np.loadtxt(tmp_path / "timeseries.csv", delimiter=",", skiprows=1)
    with open(tmp_path / "timeseries.csv") as f:
        columns = f.readline().strip().split(",")
    assert len(run["t_s"]) == table.shape[0]
    for j, c in enumerate(columns):
        # The CSV holds each number in its shortest round-trip form: equal bit for bit.
        np.testing.assert_array_equal(run[c], table[:, j], err_msg=c)


def test_synth_equals_truth_and_the_float_wav(cli, tmp_path):
    out = tmp_path / "run.wav"
    files = ["--model", MODELS / "hypoid-9x43.toml", "--housing", MODELS / "housing-9x43.toml",
             "--wear-model", MODELS / "wear.toml"]
    cli("synth", *files, "--wear", "severe", "--duration-s", "2", "--format", "float32",
        "--out", out)
    rec, truth = axlediag.synth(
        wear="severe", duration_s=2, model=MODELS / "hypoid-9x43.toml",
        housing=MODELS / "housing-9x43.toml", wear_model=MODELS / "wear.toml",
    )
    assert_same(truth, load_json(tmp_path / "run.truth.json"))
    written = axlediag.read_recording(out)
    assert rec.names == written.names and rec.frames == written.frames
    for name in rec:
        # The file holds float32 samples of the normalized signal.
        x = rec[name]
        np.testing.assert_allclose(written[name], x, rtol=0, atol=1e-6 * np.abs(x).max(), err_msg=name)


@pytest.fixture(scope="session")
def cli_diagnosis(cli, tmp_path_factory):
    """The CLI's diagnosis of a bundled recording; its library is left in the shared cache."""
    out = tmp_path_factory.mktemp("diagnose")
    cli("diagnose", DATA / "severe_2304rpm_153nm_dcf.wav", "--no-report", "--out", out)
    return load_json(out / "diagnosis.json")["diagnosis"]


def test_diagnose_equals_diagnosis_json(cli_diagnosis, cache_dir):
    rec = axlediag.read_recording(DATA / "severe_2304rpm_153nm_dcf.wav")
    got = axlediag.diagnose(rec, cache_dir=cache_dir)
    # The library comes from the cache the CLI filled (its build time and status differ).
    assert got["library_cache"]["status"] == "hit"
    assert cli_diagnosis["library_cache"]["status"] == "built"
    assert_same(got, cli_diagnosis, skip=("library_cache", "library_build_s"))
    assert got["verdict"] == cli_diagnosis["verdict"]


def test_identify_equals_the_axle_model_file(cli, tmp_path):
    import tomllib

    path = DATA / "calibration_AX-0001.wav"
    cli("identify", path, "--out", tmp_path / "cli.toml")
    got = axlediag.identify(axlediag.read_recording(path), out=tmp_path / "py.toml")
    with open(tmp_path / "cli.toml", "rb") as f:
        want = tomllib.load(f)
    with open(tmp_path / "py.toml", "rb") as f:
        written = tomllib.load(f)
    assert_same(written, want, skip=("elapsed_s",))
    assert got["serial"] == want.get("serial") == "AX-0001"
