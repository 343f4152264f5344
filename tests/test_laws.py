import numpy as np
import pytest
from conftest import flat_sig

import ftdsc_blocks as fb


def test_first_law_matches_eq_14():
    model = fb.StrictFeedbackModel(nominal=[lambda x: 0.5 * np.sin(x[0]), None])
    law = fb.ftdsc_law(model, 1, K=3.0, gamma=2.0, alpha=0.6)
    x1, x1d, x1d_dot = 0.4, 1.1, -0.3
    s1 = x1 - x1d
    x2bar = -0.5 * np.sin(x1) - 3.0 * flat_sig(s1, 0.6) - 2.0 * s1 + x1d_dot
    np.testing.assert_allclose(law.output(0, [], [x1, x1d, x1d_dot]), [x2bar, s1])


def test_last_law_outputs_u_eq_28():
    model = fb.StrictFeedbackModel(nominal=[None, lambda x: x[0] * x[1]])
    law = fb.ftdsc_law(model, 2, K=4.0, gamma=1.5, alpha=0.8)
    assert law.input_labels == ["x1", "x2", "x2d", "x2d_dot"]
    assert law.output_labels == ["u", "s2"]
    x1, x2, x2d, x2d_dot = -0.7, 0.2, 0.9, 5.0
    s2 = x2 - x2d
    u = -4.0 * flat_sig(s2, 0.8) - 1.5 * s2 - x1 * x2 + x2d_dot
    np.testing.assert_allclose(law.output(0, [], [x1, x2, x2d, x2d_dot]), [u, s2])


def test_gamma_from_bounds_matches_formula():
    rho = 0.3
    model = fb.StrictFeedbackModel(bounds=[None, lambda x: rho * x[0] ** 2])
    law = fb.ftdsc_law(model, 2, K=1.0, alpha=0.5, epsilon=0.2)
    x1, x2, x2d, x2d_dot = 1.5, 0.4, 0.1, 0.0
    s2 = x2 - x2d
    gamma = (rho * x1**2) ** 2 / (2 * 0.2) + 3 / 2
    u = -flat_sig(s2, 0.5) - gamma * s2
    assert law.output(0, [], [x1, x2, x2d, x2d_dot])[0] == pytest.approx(u, rel=1e-14)
    assert fb.gamma_from_bound(rho, 0.2) == pytest.approx(rho**2 / 0.4 + 1.5)
    # the parameter epsilon changes gamma at simulation time
    u2 = law.output(0, [], [x1, x2, x2d, x2d_dot], params={"epsilon": 1.0})[0]
    gamma2 = (rho * x1**2) ** 2 / 2 + 3 / 2
    assert u2 == pytest.approx(-flat_sig(s2, 0.5) - gamma2 * s2, rel=1e-14)


def test_law_gives_finite_outputs_with_zero_inputs(ex41_model):
    for i in (1, 2, 3):
        law = fb.ftdsc_law(ex41_model, i, K=1.0, alpha=0.5, epsilon=1.0)
        y = law.output(0, [], np.zeros(law.ninputs))
        assert np.all(np.isfinite(y)) and np.all(y == 0)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"K": 0.0, "gamma": 1.0}, ValueError, "K1 must be positive"),
        ({"K": 1.0, "gamma": -1.0}, ValueError, "gamma1 must be non-negative"),
        ({"K": 1.0, "gamma": 1.0, "alpha": 1.0}, ValueError, r"alpha must lie in .*\(0, 1\)"),
        ({"K": 1.0, "gamma": 1.0, "alpha": 0.0}, ValueError, "alpha must lie"),
        ({"K": 1.0}, ValueError, "give epsilon"),
        ({"K": 1.0, "epsilon": -2.0}, ValueError, "epsilon must be positive"),
        ({"K": "1", "gamma": 1.0}, TypeError, "K1 must be a real number"),
    ],
)
def test_law_rejects_bad_values(chain2, kwargs, error, match):
    with pytest.raises(error, match=match):
        fb.ftdsc_law(chain2, 1, **kwargs)


def test_law_rejects_bad_step(chain2):
    with pytest.raises(ValueError, match=r"step i must be an integer in 1..2"):
        fb.ftdsc_law(chain2, 3, K=1.0, gamma=1.0)
