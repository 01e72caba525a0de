#!/usr/bin/env bash
# Creates .venv/ in the checkout if missing and installs ilkit into it.
# Usage: source scripts/setup.sh [extras]   (extras e.g. "dev,envs")
# torch is pinned first: a looser torch requirement installed first pulls a multi-GB CUDA build.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
extras=${1:-}
py=${PYTHON:-$(command -v python3.11 || command -v python3)}
venv="$root/.venv"
stamp="$venv/.ilkit-installed${extras:+-$extras}"
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating $venv with $py"
  "$py" -m venv "$venv"
fi
if [ ! -f "$stamp" ] || [ "$root/pyproject.toml" -nt "$stamp" ]; then
  echo "setup: installing torch==2.13.0 (CPU) and ilkit${extras:+[$extras]}"
  "$venv/bin/python" -m pip install -q --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
  "$venv/bin/python" -m pip install -q torch==2.13.0 2>&1 | grep -v '^WARNING: Location' || true
  "$venv/bin/python" -m pip install -q -e "$root${extras:+[$extras]}" 2>&1 | grep -v '^WARNING: Location' || true
  "$venv/bin/python" -c "import ilkit, torch" || { echo "setup: install failed"; exit 1; }
  touch "$stamp"
fi
