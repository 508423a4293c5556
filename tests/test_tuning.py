"""The committed PI gains are what the documented tuning method finds."""
import pytest

from fmus.controller.pi import tuning
from fmus.controller.pi import PI_GAINS


def test_committed_gains_are_reproduced_by_the_tuning():
    result = tuning.tune()
    assert result.k_p == pytest.approx(PI_GAINS["K_p"], rel=1e-4)
    assert result.k_i == pytest.approx(PI_GAINS["K_i"], rel=1e-4)
    assert result.max_sensitivity <= tuning.M_S_MAX + 1e-6
    assert result.gain_margin > 2.0 and result.phase_margin_deg > 30.0


def test_tuning_trades_error_for_robustness():
    loop = tuning.LinearLoop()
    # higher gains would track better but break the sensitivity bound
    assert loop.cost(2 * PI_GAINS["K_p"], PI_GAINS["K_i"]) < loop.cost(PI_GAINS["K_p"], PI_GAINS["K_i"])
    assert loop.max_sensitivity(2 * PI_GAINS["K_p"], PI_GAINS["K_i"]) > tuning.M_S_MAX
