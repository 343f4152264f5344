"""One conformance test over every controller the library ships."""

import numpy as np
import pytest

import ftdsc_blocks as fb

# keyword arguments that build each registered controller for an order-n model
BUILD = {
    "ftdsc": lambda model: {"K": 2.0, "gamma": 1.0, "alpha": 0.7, "tau": 0.01},
    "dsc": lambda model: {"K": 2.0, "tau": 0.01},
    "fts": lambda model: {"beta": [1.0] * model.order},
    "backstepping": lambda model: {"c": [1.0] * model.order},
}


def test_every_registered_controller_has_build_arguments():
    assert set(BUILD) == set(fb.CONTROLLERS)


@pytest.fixture(params=sorted(fb.CONTROLLERS))
def name(request):
    return request.param


@pytest.mark.parametrize("n", [1, 2, 3])
def test_conformance(name, n):
    model = fb.StrictFeedbackModel(order=n)
    ctrl = fb.CONTROLLERS[name](model, **BUILD[name](model))
    states = [f"x{k}" for k in range(1, n + 1)]
    # named signals per the design table
    assert ctrl.input_labels[:n] == states
    assert set(ctrl.input_labels[n:]) <= set(fb.reference_signal_names(n))
    assert ctrl.output_labels[0] == "u"
    # finite outputs with all-zero inputs; u = 0 at the origin with zero reference
    y = ctrl.output(0.0, np.zeros(ctrl.nstates), np.zeros(ctrl.ninputs))
    assert np.all(np.isfinite(y)) and y[0] == 0.0
    loop = fb.closed_loop(fb.plant(model), ctrl, fb.constant_reference(0.0, order=n))
    x0 = fb.initial_state(loop, plant=np.zeros(n))
    assert np.all(x0 == 0)
    assert fb.signal(fb.simulate(loop, 0.1, x0), "u").tolist() == [0.0] * fb.DEFAULTS["n_points"]
    # finite outputs at an arbitrary state too
    y = ctrl.output(0.3, np.full(ctrl.nstates, 0.5), np.linspace(-1, 1, ctrl.ninputs))
    assert np.all(np.isfinite(y))


def test_wrong_plant_order_is_a_clear_error(name):
    model = fb.StrictFeedbackModel(order=3)
    ctrl = fb.CONTROLLERS[name](model, **BUILD[name](model))
    with pytest.raises(ValueError, match="built for another order"):
        fb.closed_loop(fb.plant(fb.StrictFeedbackModel(order=2)), ctrl, fb.sine_reference())


def test_swapping_is_one_argument(ex41_model):
    p, ref = fb.plant(ex41_model), fb.sine_reference()
    for ctrl in (
        fb.ftdsc_controller(ex41_model, K=[20, 30, 30], gamma=5, tau=0.01),
        fb.dsc_controller(ex41_model, K=[40, 40, 60], tau=0.01),
    ):
        loop = fb.closed_loop(p, ctrl, ref)
        resp = fb.simulate(loop, 2.0, fb.initial_state(loop, plant=[0.2, 0.2, 0.2]))
        assert np.abs(fb.signal(resp, "e")[resp.time > 1]).max() < 0.1
