"""Test-session hooks shared by every test file."""

from __future__ import annotations

from collections.abc import Generator

import pytest

from tests import helpers


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Generator[None, None, None]:
    """A test that fails in its body kills the programs it started there (``tests.helpers.Proc``)
    and left running: a failed assertion before ``stop()`` must not leave an ``autopilot run``
    retrying a pty's path for the rest of the session, where it would open the pty a later test
    gets under the same number. Programs of a passing test, and of fixtures, are left to their
    owners."""
    first = len(helpers._started)
    outcome = yield
    if outcome.excinfo is not None:
        for p in helpers._started[first:]:
            if p.poll() is None:
                p.kill()
                p.wait()
