#!/usr/bin/env bash
# Command 2: set up .venv/ with the test and env extras if needed, then run the test suite.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup.sh" dev,envs
cd "$root"
export SDL_VIDEODRIVER=dummy MPLBACKEND=Agg
exec "$root/.venv/bin/python" -m pytest -q "$@"
