import subprocess
import sys

import pytest

from ilkit.data.lock import holding
from ilkit.errors import IlkitError


@pytest.mark.skipif(sys.platform == "win32", reason="flock is POSIX")
def test_a_second_process_is_refused_with_the_holders_pid_until_the_holder_dies(tmp_path, lock_holder):
    proc = lock_holder(tmp_path / "run")
    with pytest.raises(IlkitError, match=rf"DAgger run .*run is in use by another process \(pid {proc.pid}\)"):
        with holding(tmp_path / "run", "DAgger run"):
            pass
    proc.kill()
    proc.wait()
    with holding(tmp_path / "run", "DAgger run"):  # the kernel dropped the dead holder's lock
        assert (tmp_path / "run" / ".lock").read_text().strip() != str(proc.pid)


@pytest.mark.skipif(sys.platform == "win32", reason="flock is POSIX")
def test_the_lock_is_reentrant_within_a_process_and_released_after(tmp_path):
    with holding(tmp_path / "a", "x"):
        with holding(tmp_path / "a", "x"):
            pass
        with holding(tmp_path / "a", "x"):  # still held by the outer block, entered again
            pass
    code = "import sys; from ilkit.data.lock import holding\nwith holding(sys.argv[1], 'x'): print('held')"
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "a")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "held"
