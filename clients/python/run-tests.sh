#!/usr/bin/env bash
# Runs the Python client's tests against a real server binary.
#
#   clients/python/run-tests.sh [pytest args...]
#
# COGNIPLAN_PY_VENV  the virtual environment to create or reuse (default ~/.cache/cogniplan-venv)
# COGNIPLAN_BIN      the server binary (default target/debug/cogniplan of the repository)
# PYTHON             the interpreter that creates the venv (default python3; 3.10 or newer)
#
# Needs only Python with venv/pip (network access to PyPI on the first run) and a built binary.
# The package and its test extra are reinstalled whenever pyproject.toml changes.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
venv="${COGNIPLAN_PY_VENV:-$HOME/.cache/cogniplan-venv}"
python="${PYTHON:-python3}"

bin="${COGNIPLAN_BIN:-$repo/target/debug/cogniplan}"
case "$bin" in /*) ;; *) bin="$PWD/$bin" ;; esac
if [ ! -x "$bin" ]; then
    echo "run-tests.sh: no server binary at $bin; build it (cargo build) or set COGNIPLAN_BIN" >&2
    exit 2
fi
export COGNIPLAN_BIN="$bin"

if [ ! -x "$venv/bin/python" ]; then
    echo "run-tests.sh: creating the virtual environment $venv"
    "$python" -m venv "$venv"
fi
stamp="$venv/.cogniplan-client-installed"
want="$(cd "$here" && cat pyproject.toml | cksum) $here"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ] \
    || ! "$venv/bin/python" -c "import cogniplan_client, grpc_tools, pytest" 2>/dev/null; then
    echo "run-tests.sh: installing cogniplan-client[test] into $venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -e "$here[test]"
    echo "$want" > "$stamp"
fi

cd "$here"
exec "$venv/bin/python" -m pytest "$@"
