"""The test tiers (tests/conftest.py): a test marked ``learning`` runs only when ``-m`` names the marker.

Each case runs pytest in this process (pytester) on a small suite that uses this project's conftest.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

SUITE = """
import pytest

def test_fast():
    pass

@pytest.mark.learning
def test_learns():
    pass

@pytest.mark.learning
@pytest.mark.slow
def test_learns_slowly():
    pass
"""


@pytest.fixture
def suite(pytester):
    pytester.makeconftest((Path(__file__).with_name("conftest.py")).read_text())
    pytester.makeini("[pytest]\nmarkers =\n    slow: slow\n    learning: learning tier\n")
    pytester.makepyfile(test_suite=SUITE)
    return pytester


@pytest.mark.parametrize("arguments, ran", [
    ([], ["test_fast"]),
    (["-m", "not slow"], ["test_fast"]),  # the README's command
    (["-m", "learning"], ["test_learns", "test_learns_slowly"]),  # .ci/run's learning tier
    (["-m", "learning and not slow"], ["test_learns"]),
    (["-m", "not learning"], ["test_fast"]),
    (["-m", "slow"], []),
])
def test_learning_tests_run_only_when_named(suite, arguments, ran):
    result = suite.runpytest("-p", "no:cacheprovider", *arguments)
    passed = sorted(report.nodeid.split("::")[-1] for report in result.reprec.getreports("pytest_runtest_logreport")
                    if report.when == "call" and report.passed)
    assert passed == ran
    left_out = "learning-tier test" in result.stdout.str()
    assert left_out == ("learning" not in " ".join(arguments)), result.stdout.str()[-500:]
