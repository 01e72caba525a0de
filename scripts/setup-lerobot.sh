#!/usr/bin/env bash
# The separate environment `ilkit bench speed` times LeRobot's diffusion and ACT in (about 6.7 GB).
# Usage: scripts/setup-lerobot.sh [DIR]   (default .venv-lerobot, the bench's lerobot_python default)
set -euo pipefail
dir="${1:-.venv-lerobot}"
python -m venv "$dir"
"$dir/bin/pip" install torch==2.14.1 torchvision==0.29.1 'lerobot<0.4'
echo "LeRobot environment ready: $dir/bin/python (ilkit bench speed --set lerobot_python=$dir/bin/python)"
