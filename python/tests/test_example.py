"""The worked example of docs/python.md runs headless and draws its figure."""

import os
import subprocess
import sys

from conftest import EXAMPLE, REPO


def test_worked_example_writes_its_figure(tmp_path, cache_dir):
    out = tmp_path / "order_spectrum.png"
    env = dict(os.environ, MPLBACKEND="Agg", AXLEDIAG_CACHE=str(cache_dir))
    r = subprocess.run(
        [sys.executable, str(EXAMPLE), str(out)], cwd=REPO, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert "diagnosis:" in r.stdout and "wrote" in r.stdout
    # A PNG with both curves drawn: more than a blank canvas's few colours.
    import matplotlib.image as mpimg
    import numpy as np

    img = mpimg.imread(out)
    assert img.shape[0] > 300 and img.shape[1] > 600
    rgb = img[..., :3].reshape(-1, 3)
    blue = np.sum((rgb[:, 2] > 0.6) & (rgb[:, 0] < 0.45))
    red = np.sum((rgb[:, 0] > 0.7) & (rgb[:, 2] < 0.3))
    assert blue > 500 and red > 500, f"{blue} blue, {red} red pixels"


def test_the_example_in_docs_python_md_runs(tmp_path, cache_dir):
    # The first ```python block of the page, run where `data/` is the repository's.
    text = (REPO / "docs" / "python.md").read_text(encoding="utf-8")
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "data").symlink_to(REPO / "data")
    env = dict(os.environ, MPLBACKEND="Agg", AXLEDIAG_CACHE=str(cache_dir))
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "order_spectrum.png").stat().st_size > 10_000
