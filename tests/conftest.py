"""Shared test configuration.

Hypothesis runs derandomised with a fixed budget in CI (``CI=true``) so that a
failure is reproducible from the log; locally the ``dev`` profile explores more.
"""

import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    max_examples=60,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", max_examples=100, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


# A test module may define start_in_background() (and stop_background()): long subprocess work
# that its fixtures wait for, started as soon as one of its tests is selected, so that it runs
# beside the rest of the suite (test_reproducibility.py's compiling run)
_started = []


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(session, config, items):
    if config.option.collectonly:
        return
    seen = set()
    for item in items:
        module = getattr(item, "module", None)
        start = getattr(module, "start_in_background", None)
        if start is not None and module not in seen:
            seen.add(module)
            start()
            _started.append(module)


def pytest_sessionfinish(session, exitstatus):
    for module in _started:
        stop = getattr(module, "stop_background", None)
        if stop is not None:
            stop()
