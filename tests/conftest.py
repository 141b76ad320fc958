import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
STUDIES = os.path.join(ROOT, "studies")
LW1X = os.path.join(STUDIES, "lw1x_race.toml")
M4 = os.path.join(STUDIES, "m4_race.toml")


@pytest.fixture(scope="session")
def lw1x():
    from orchestrator import boat, scenario
    return boat.build(scenario.load(LW1X))


@pytest.fixture(scope="session")
def m4():
    from orchestrator import boat, scenario
    return boat.build(scenario.load(M4))


def fresh(path, **overrides):
    """A newly built boat (units may be mutated by a test)."""
    from orchestrator import boat, scenario
    data = scenario.with_overrides(scenario.load(path),
                                   [f"{k}={v}" for k, v in overrides.items()], path)
    return boat.build(data)
