import numpy as np
import pytest

import ftdsc_blocks as fb


def test_controller_is_one_block_outside_and_a_diagram_inside(ex41_model):
    ctrl = fb.ftdsc_controller(ex41_model, K=[20, 30, 30], gamma=[5, 5, 5], tau=[0.01, 0.01])
    assert ctrl.input_labels == ["x1", "x2", "x3", "x1d", "x1d_dot"]
    assert ctrl.output_labels[0] == "u"
    for sig in ["s1", "s2", "s3", "x2bar", "x3bar", "x2d", "x3d", "x2d_dot", "y2", "y3"]:
        assert sig in ctrl.output_labels
    assert sorted(ctrl.syslist_index) == ["filter2", "filter3", "law1", "law2", "law3"]
    assert ctrl.params["tau3"] == 0.01 and ctrl.params["K2"] == 30


def test_controller_outputs_finite_and_zero_for_zero_inputs(ex41_model):
    for gamma, eps in [([5, 5, 5], None), (None, 0.5)]:
        ctrl = fb.ftdsc_controller(ex41_model, K=1.0, gamma=gamma, tau=0.01, epsilon=eps)
        y = ctrl.output(0, np.zeros(ctrl.nstates), np.zeros(ctrl.ninputs))
        assert np.all(np.isfinite(y)) and np.all(y == 0)


def test_scalar_gains_broadcast(ex41_model):
    ctrl = fb.ftdsc_controller(ex41_model, K=2.0, gamma=1.0, tau=0.02)
    assert [ctrl.params[k] for k in ("K1", "K2", "K3", "tau2", "tau3")] == [2, 2, 2, 0.02, 0.02]


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"K": [1, 2], "gamma": 1}, ValueError, r"K must have 3 entries \(K1..K3\), got 2"),
        ({"K": 1, "gamma": [1, 1]}, ValueError, r"gamma must have 3 entries"),
        ({"K": 1, "gamma": 1, "tau": [0.01] * 3}, ValueError, r"tau must have 2 entries \(tau2..tau3\)"),
        ({"K": 1, "gamma": 1, "tau": [0.01, -0.01]}, ValueError, "tau3 must be positive"),
        ({"K": [1, -1, 1], "gamma": 1}, ValueError, "K2 must be positive"),
        ({"K": 1, "gamma": [1, -5, 1]}, ValueError, "gamma2 must be non-negative"),
        ({"K": 1, "gamma": 1, "alpha": 1.2}, ValueError, "alpha must lie in the open interval"),
        ({"K": 1, "gamma": 1, "epsilon": 0}, ValueError, "epsilon must be positive"),
        ({"K": 1, "gamma": None}, ValueError, "needs epsilon"),
    ],
)
def test_controller_rejects_bad_values(ex41_model, kwargs, error, match):
    with pytest.raises(error, match=match):
        fb.ftdsc_controller(ex41_model, **kwargs)


def test_gamma_omitted_without_bounds_is_an_error(chain2):
    with pytest.raises(ValueError, match="no bounds rho_i to compute it from"):
        fb.ftdsc_controller(chain2, K=[1, 1], epsilon=0.5)
    with pytest.raises(ValueError, match="no bounds"):
        fb.ftdsc_controller(chain2, K=[1, 1], gamma=[1, None], epsilon=0.5)


def test_controller_needs_a_model():
    with pytest.raises(TypeError, match="model must be a StrictFeedbackModel"):
        fb.ftdsc_controller(3, K=1, gamma=1)
