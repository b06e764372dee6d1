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
    # spectrum.csv's numbers are rounded: frequencies to 1e-6 Hz, amplitudes to 7 digits.
    np.testing.assert_allclose(feats.spectrum_freq_hz, body[:, 0], rtol=0, atol=5.1e-7)
    for j, col in enumerate(header[1:], start=1):
        channel = col.split(" ")[0].split("[")[0]
        if channel in feats.spectra:
            np.testing.assert_allclose(
                feats.spectra[channel], body[:, j], rtol=5.1e-7, atol=1e-300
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
    # `regime_label` is the bindings' addition (the label the CLI prints).
    assert_same(got, want, skip=("regime_label",))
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
    for spec in written.specs:
        # The file holds float32 samples of the signal over its full scale: 2^-24 of it.
        full_scale = spec["full_scale"] / spec["sensitivity"]
        name = spec["name"]
        np.testing.assert_allclose(
            written[name], rec[name], rtol=0, atol=2.0**-24 * full_scale, err_msg=name
        )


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


def test_identify_equals_the_axle_model_file(tmp_path, cache_dir):
    import os
    import subprocess
    import tomllib

    from conftest import cli_binary

    path = DATA / "calibration_AX-0001.wav"
    # The CLI's run beside the Python call (which releases the GIL): the slowest check here.
    proc = subprocess.Popen(
        [str(cli_binary()), "identify", str(path), "--out", str(tmp_path / "cli.toml")],
        cwd=REPO, env=dict(os.environ, AXLEDIAG_CACHE=str(cache_dir)),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    got = axlediag.identify(axlediag.read_recording(path), out=tmp_path / "py.toml")
    _, err = proc.communicate()
    assert proc.returncode == 0, err
    with open(tmp_path / "cli.toml", "rb") as f:
        want = tomllib.load(f)
    with open(tmp_path / "py.toml", "rb") as f:
        written = tomllib.load(f)
    # When and how long: the only fields that differ between two identical runs.
    assert_same(written, want, skip=("elapsed_s", "identified_at"))
    assert got["serial"] == want.get("serial") == "AX-0001"
