"""examples/quickstart.py runs as written, and docs/guide/python.md shows its code."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "quickstart.py"


def marked_block(text: str) -> str:
    return text.split("# --- the block docs/guide/python.md shows", 1)[1].split("\n", 1)[1].split("# --- end of the block ---")[0]


def test_the_guide_shows_the_examples_code():
    guide = (ROOT / "docs" / "guide" / "python.md").read_text()
    first = re.search(r"```python\n(.*?)```", guide, re.S).group(1)
    assert marked_block(EXAMPLE.read_text()) in first and "import ilkit" in first


def test_quickstart_runs_as_written_and_reruns(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    runs = [subprocess.run([sys.executable, str(EXAMPLE), str(tmp_path / "qs")], capture_output=True, text=True, env=env,
                           timeout=300) for _ in range(2)]
    for proc in runs:
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert re.search(r"mdn success [01]\.\d\d \(failed seeds \[.*\]\), expert 1\.00", proc.stdout), proc.stdout
        assert "10 demos; ilkit/Fork-v0 observation (6,), policy mdn" in proc.stdout
    assert "trained in" in runs[0].stdout and "trained in" not in runs[1].stdout, "the rerun reuses the saved run"
