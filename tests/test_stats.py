import pytest

from binpick.errors import ScenarioError
from binpick.experiments.stats import percentile, wilson


def test_wilson_matches_known_values():
    r = wilson(95, 100)
    assert r.value == 0.95
    assert r.low == pytest.approx(0.8882, abs=1e-4) and r.high == pytest.approx(0.9785, abs=1e-4)


def test_wilson_edges():
    assert wilson(0, 10).low == 0.0 and wilson(10, 10).high == pytest.approx(1.0)
    assert wilson(0, 10).high == pytest.approx(0.2775, abs=1e-4)
    assert wilson(0, 0).trials == 0
    with pytest.raises(ScenarioError, match="successes=5, trials=3"):
        wilson(5, 3)
    with pytest.raises(ScenarioError, match="trials=-1"):
        wilson(0, -1)


def test_percentile():
    assert percentile([1, 2, 3, 4], 50) == 2.5
