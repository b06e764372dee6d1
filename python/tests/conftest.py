"""Shared fixtures: the repository's paths, the command-line binary the Python values are
checked against, and a signature-library cache shared by the CLI and the bindings."""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data"
MODELS = REPO / "models"
FORMATS = REPO / "tests" / "fixtures" / "formats"
EXAMPLE = REPO / "python" / "examples" / "order_spectrum.py"


def cli_binary() -> Path:
    """The axlediag binary: $AXLEDIAG_BIN, else the debug build `cargo test` leaves."""
    p = Path(os.environ.get("AXLEDIAG_BIN", REPO / "target" / "debug" / "axlediag"))
    if not p.is_file():
        pytest.fail(f"no axlediag binary at {p}: run `cargo build` or set AXLEDIAG_BIN")
    return p


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory) -> Path:
    """A signature-library cache of this test run (the user's stays untouched)."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="session")
def cli(cache_dir):
    """Runs `axlediag ARGS…` from the repository root; fails the test with its stderr."""

    def run(*args: str) -> subprocess.CompletedProcess:
        env = dict(os.environ, AXLEDIAG_CACHE=str(cache_dir))
        r = subprocess.run(
            [str(cli_binary()), *map(str, args)],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
        )
        if r.returncode != 0:
            pytest.fail(f"axlediag {' '.join(map(str, args))} exited {r.returncode}:\n{r.stderr}")
        return r

    return run


def load_json(path: Path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


# Block-wise (the CLI) and whole-recording (here) analyses sum in other orders, and rayon's
# parallel channel passes may too: equal to round-off, not bit for bit.
REL_TOL = 1e-9
ABS_TOL = 1e-12


def assert_same(got, want, path="$", skip=()):
    """`got` (from Python) equals `want` (from a JSON file) key for key; numbers to round-off;
    numpy arrays compared as lists; keys named in `skip` are left out at any depth."""
    import numpy as np

    if isinstance(got, np.ndarray):
        got = got.tolist()
    if isinstance(want, dict):
        assert isinstance(got, dict), f"{path}: {type(got).__name__}, expected a dict"
        keys = set(want) - set(skip)
        assert keys == set(got) - set(skip), f"{path}: keys {sorted(set(got) ^ set(want))} differ"
        for k in keys:
            assert_same(got[k], want[k], f"{path}.{k}", skip)
    elif isinstance(want, list):
        assert isinstance(got, (list, tuple)), f"{path}: {type(got).__name__}, expected a list"
        assert len(got) == len(want), f"{path}: {len(got)} items, expected {len(want)}"
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same(g, w, f"{path}[{i}]", skip)
    elif isinstance(want, bool) or want is None or isinstance(want, str):
        assert got == want, f"{path}: {got!r}, expected {want!r}"
    elif isinstance(want, (int, float)):
        assert isinstance(got, (int, float)) and not isinstance(got, bool), f"{path}: {got!r}"
        if got == want:  # also ±inf, which TOML files hold
            return
        assert abs(got - want) <= ABS_TOL + REL_TOL * abs(want), f"{path}: {got!r}, expected {want!r}"
    else:
        raise AssertionError(f"{path}: unexpected JSON value {want!r}")
