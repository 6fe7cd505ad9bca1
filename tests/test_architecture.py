"""The package's architecture: the import-linter contracts of ``pyproject.toml`` (layers, no cycles).

Apps (train, evaluate, studies, demo) sit on reporting and training, which are independent of each
other; training sits on algorithms, algorithms on modules and envs, which are independent too. No
package has an import cycle between its modules, counting imports inside functions.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_import_contracts_hold():
    lint_imports = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    if not Path(lint_imports).exists():
        pytest.fail("lint-imports is missing: install the dev extra (pip install -e '.[dev]')")
    result = subprocess.run([lint_imports, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
