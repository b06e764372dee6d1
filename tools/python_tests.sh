#!/usr/bin/env bash
# The Python bindings' tests: builds python/ (PyO3, maturin) into a virtualenv under target/
# in the dev profile — reusing the dependencies `cargo test` compiled — and runs pytest on
# python/tests against the CLI binary `cargo test` built (target/debug/axlediag).
# pytest exits non-zero when it collects no test, so an empty run fails CI too.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/pyvenv
# --system-site-packages: numpy, pytest, matplotlib and maturin already installed are used
# as they are; only what is missing is installed into the virtualenv.
[ -x "$venv/bin/python" ] || python3 -m venv --system-site-packages "$venv"
py="$venv/bin/python"
missing=$("$py" - <<'PY'
import importlib.util
print(" ".join(m for m in ("numpy", "pytest", "matplotlib") if importlib.util.find_spec(m) is None))
PY
)
# maturin is a program: the one on PATH, else one installed into the virtualenv.
maturin=maturin
if ! maturin --version >/dev/null 2>&1; then
  missing="$missing maturin"
  maturin="$venv/bin/maturin"
fi
if [ -n "${missing// /}" ]; then
  "$py" -m pip install --quiet $missing
fi
"$maturin" --version

start=$(date +%s)
(cd python && VIRTUAL_ENV="$PWD/../$venv" "$maturin" develop --locked --quiet)
echo "python bindings built in $(( $(date +%s) - start )) s"

AXLEDIAG_BIN="${AXLEDIAG_BIN:-$PWD/target/debug/axlediag}" MPLBACKEND=Agg \
  "$py" -m pytest python/tests -q -p no:cacheprovider
