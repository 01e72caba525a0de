#!/usr/bin/env bash
# Command 1: set up .venv/ if needed, then run the main job on the built-in Fork env (no downloads).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup.sh"
exec "$root/.venv/bin/ilkit" demo --config "$root/configs/demo.yaml" "$@"
