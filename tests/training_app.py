"""Run the training app (``python -m warehouse_marl.train``) as a user does, in a subprocess, for the
tests that drive it end to end (imported as a plain module, as ``machine_paths`` is)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

# A guard against a hung run, not a speed check (benchmarks/ measure speed): the longest runs here
# take minutes on an idle 2-core machine and several times that on a busy one (a 4.5-min MASAC test
# ran past 600 s beside four training jobs).
TRAINING_TIMEOUT_S = 1800


def train(*overrides: str, cwd: Path, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``warehouse_marl.train`` with Hydra ``overrides`` in ``cwd``; with ``check``, a non-zero exit
    fails the calling test with the end of stderr."""
    result = subprocess.run([sys.executable, "-m", "warehouse_marl.train", *overrides], cwd=cwd, capture_output=True,
                            text=True, timeout=TRAINING_TIMEOUT_S, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    if check and result.returncode != 0:
        raise AssertionError(f"training failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return result
