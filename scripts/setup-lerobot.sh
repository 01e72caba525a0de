#!/usr/bin/env bash
# Builds a virtual environment with LeRobot in the checkout, for the LeRobot acceptance tests
# (tests/data/interop/test_lerobot_loaders.py) and for loading `ilkit export lerobot` output by hand.
# Usage: bash scripts/setup-lerobot.sh [0.3|0.4]   (default 0.3)
#   0.3 -> .venv-lerobot   LeRobot 0.3.2 (reads the v2.1 layout)  with torch 2.14.1
#   0.4 -> .venv-lerobot4  LeRobot 0.4.4 (reads the v3.0 layout)  with torch 2.10.0 (0.4.4 needs torch < 2.11)
# Several GB each (torch and its CUDA libraries); needs Python 3.11 and PyPI. Run again to repair.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
which=${1:-0.3}
case "$which" in
  0.3) venv="$root/.venv-lerobot"; pins=(torch==2.14.1 torchvision==0.29.1 lerobot==0.3.2) ;;
  0.4) venv="$root/.venv-lerobot4"; pins=(torch==2.10.0 torchvision==0.25.0 lerobot==0.4.4) ;;
  *) echo "setup-lerobot: unknown version '$which': use 0.3 or 0.4" >&2; exit 2 ;;
esac
py=${PYTHON:-$(command -v python3.11 || true)}
if [ -z "$py" ]; then echo "setup-lerobot: python3.11 not found (set PYTHON=...)" >&2; exit 1; fi
if [ ! -x "$venv/bin/python" ]; then
  echo "setup-lerobot: creating $venv with $py"
  "$py" -m venv "$venv"
fi
echo "setup-lerobot: installing ${pins[*]} into $venv"
"$venv/bin/python" -m pip install -q --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
"$venv/bin/python" -m pip install -q "${pins[@]}" 2>&1 | grep -v '^WARNING: Location' || true
"$venv/bin/python" -c "from lerobot.datasets.lerobot_dataset import LeRobotDataset; import lerobot; print('setup-lerobot: lerobot', lerobot.__version__, 'in $venv')" \
  || { echo "setup-lerobot: install failed" >&2; exit 1; }
