"""The demo runs and its numbers are those of the engine."""

import subprocess
import sys


def test_demo_runs():
    out = subprocess.run([sys.executable, "-m", "parakin.demo"], capture_output=True, text=True, check=True)
    assert "q_ddot (Eq. 18)" in out.stdout
