"""Closed loops against independently written flat right-hand sides."""

import control as ct
import numpy as np
import pytest
from conftest import flat_sig
from scipy.integrate import solve_ivp

import ftdsc_blocks as fb

TOL = {"rtol": 1e-8, "atol": 1e-8}
TWO_PI = 2 * np.pi


def assert_trajectories_agree(actual, desired):
    """Agreement to solver tolerance: 1e-5 relative to each state's range."""
    scale = np.abs(desired).max(axis=1, keepdims=True)
    assert np.all(np.abs(actual - desired) <= 1e-5 * scale + 1e-8)


def ex41_flat(tau, K=(20, 30, 30), gamma=(5, 5, 5), alpha=0.7):
    """Eqs. (12)-(29) for Example 4.1 as one function of (x1, x2, x3, x2d, x3d)."""
    K1, K2, K3 = K
    g1, g2, g3 = gamma

    def virtual(t, z):
        x1, x2, x3, x2d, x3d = z
        x1d, x1d_dot = np.sin(TWO_PI * t), TWO_PI * np.cos(TWO_PI * t)
        s1 = x1 - x1d
        x2bar = -K1 * flat_sig(s1, alpha) - g1 * s1 + x1d_dot
        x2d_dot = (x2bar - x2d) / tau
        s2 = x2 - x2d
        x3bar = -K2 * flat_sig(s2, alpha) - g2 * s2 + x2d_dot
        x3d_dot = (x3bar - x3d) / tau
        s3 = x3 - x3d
        u = -K3 * flat_sig(s3, alpha) - g3 * s3 + x3d_dot
        return x2bar, x3bar, x2d_dot, x3d_dot, u, (s1, s2, s3)

    def rhs(t, z):
        x1, x2, x3 = z[:3]
        _, _, x2d_dot, x3d_dot, u, _ = virtual(t, z)
        return [x2 + x1**2 * np.sin(x1), x3, u, x2d_dot, x3d_dot]

    def z0(x):
        # x2d(0) = x2bar(0); with it x2d'(0) = 0 and x3d(0) = x3bar(0)
        z = np.array([*x, 0.0, 0.0])
        z[3] = virtual(0.0, z)[0]
        z[4] = virtual(0.0, z)[1]
        return z

    return rhs, virtual, z0


def ex41_loop(model, tau):
    ctrl = fb.ftdsc_controller(model, K=[20, 30, 30], gamma=[5, 5, 5], alpha=0.7, tau=tau)
    return fb.closed_loop(fb.plant(model), ctrl, fb.sine_reference(1.0, 1.0))


@pytest.mark.parametrize("tau", [0.01, 0.005])
def test_example_41_matches_flat_rhs(ex41_model, tau):
    loop = ex41_loop(ex41_model, tau)
    rhs, virtual, z0 = ex41_flat(tau)
    x0 = fb.initial_state(loop, plant=[0.2, 0.2, 0.2])
    np.testing.assert_allclose(x0, z0([0.2, 0.2, 0.2]), rtol=1e-14)

    # the right-hand sides agree to rounding at arbitrary states
    rng = np.random.default_rng(1)
    for _ in range(20):
        t, z = rng.uniform(0, 5), rng.normal(scale=2.0, size=5)
        np.testing.assert_allclose(loop._rhs(t, z, []), rhs(t, z), rtol=1e-12, atol=1e-9)

    T = 2.0
    resp = fb.simulate(loop, T, x0, method="RK45", **TOL)
    ref = solve_ivp(rhs, (0, T), z0([0.2, 0.2, 0.2]), method="RK45", t_eval=resp.time, **TOL)
    assert_trajectories_agree(resp.states, ref.y)
    out = {name: resp.outputs[k] for k, name in enumerate(loop.output_labels)}
    u_flat = np.array([virtual(t, z)[4] for t, z in zip(ref.t, ref.y.T)])
    np.testing.assert_allclose(out["u"], u_flat, rtol=1e-4, atol=1e-3 * np.abs(u_flat).max())
    np.testing.assert_allclose(out["e"], ref.y[0] - np.sin(TWO_PI * ref.t), atol=1e-5)
    # tracking: the error settles to a small band (the paper's Fig. 1/3 scale)
    assert np.abs(out["e"][resp.time > 1.0]).max() < 0.05


def test_fourth_order_plant_with_nominal_terms_matches_flat_rhs():
    f = [
        lambda x: 0.5 * np.sin(x[0]),
        lambda x: 0.2 * x[0] * x[1],
        lambda x: -0.5 * x[2] + x[0] ** 2,
        lambda x: 0.1 * x[0] * x[3] + np.cos(x[1]) - 1.0,
    ]
    d = [None, lambda x: 0.3 * x[1] * np.cos(x[0]), None, lambda x: 0.2 * np.sin(x[2])]
    rho = [None, lambda x: 0.3 * abs(x[1]), None, lambda x: 0.2]
    model = fb.StrictFeedbackModel(nominal=f, uncertainty=d, bounds=rho)
    K, alpha, eps, tau = [5.0, 6.0, 7.0, 8.0], 0.8, 0.5, [0.02, 0.03, 0.04]
    gamma_const = [None, None, 2.0, None]  # mixed: from bounds and constant
    ref_fun = (
        lambda t: 0.5 * np.sin(t) + 0.2,
        lambda t: 0.5 * np.cos(t),
    )
    ctrl = fb.ftdsc_controller(model, K=K, gamma=gamma_const, alpha=alpha, tau=tau, epsilon=eps)
    loop = fb.closed_loop(fb.plant(model), ctrl, fb.function_reference(ref_fun[0], [ref_fun[1]]))

    def gam(i, x):
        if i == 2:
            return 2.0
        r = [0.0, 0.3 * abs(x[1]), 0.0, 0.2][i]
        return r**2 / (2 * eps) + 1.5

    def parts(t, z):
        x, xd = z[:4], z[4:]  # xd = (x2d, x3d, x4d)
        s1 = x[0] - ref_fun[0](t)
        bar = [0.0] * 5
        dot = [0.0] * 5
        bar[2] = -0.5 * np.sin(x[0]) - K[0] * flat_sig(s1, alpha) - gam(0, x) * s1 + ref_fun[1](t)
        dot[2] = (bar[2] - xd[0]) / tau[0]
        s2 = x[1] - xd[0]
        bar[3] = -0.2 * x[0] * x[1] - K[1] * flat_sig(s2, alpha) - gam(1, x) * s2 + dot[2]
        dot[3] = (bar[3] - xd[1]) / tau[1]
        s3 = x[2] - xd[1]
        bar[4] = -(-0.5 * x[2] + x[0] ** 2) - K[2] * flat_sig(s3, alpha) - gam(2, x) * s3 + dot[3]
        dot[4] = (bar[4] - xd[2]) / tau[2]
        s4 = x[3] - xd[2]
        u = (
            -K[3] * flat_sig(s4, alpha)
            - gam(3, x) * s4
            - (0.1 * x[0] * x[3] + np.cos(x[1]) - 1.0)
            + dot[4]
        )
        return bar, dot, u

    def rhs(t, z):
        x = z[:4]
        _, dot, u = parts(t, z)
        return [
            x[1] + 0.5 * np.sin(x[0]),
            x[2] + 0.2 * x[0] * x[1] + 0.3 * x[1] * np.cos(x[0]),
            x[3] - 0.5 * x[2] + x[0] ** 2,
            u + 0.1 * x[0] * x[3] + np.cos(x[1]) - 1.0 + 0.2 * np.sin(x[2]),
            dot[2],
            dot[3],
            dot[4],
        ]

    xp0 = [1.0, -0.5, 0.3, 0.0]
    z0 = np.array([*xp0, 0.0, 0.0, 0.0])
    for k in range(3):  # filters on their inputs, in order
        z0[4 + k] = parts(0.0, z0)[0][2 + k]
    x0 = fb.initial_state(loop, plant=xp0)
    np.testing.assert_allclose(x0, z0, rtol=1e-13)

    rng = np.random.default_rng(2)
    for _ in range(20):
        t, z = rng.uniform(0, 5), rng.normal(size=7)
        np.testing.assert_allclose(loop._rhs(t, z, []), rhs(t, z), rtol=1e-12, atol=1e-9)

    resp = fb.simulate(loop, 3.0, x0, method="RK45", **TOL)
    ref = solve_ivp(rhs, (0, 3.0), z0, method="RK45", t_eval=resp.time, **TOL)
    assert_trajectories_agree(resp.states, ref.y)
    e = resp.outputs[loop.output_labels.index("e")]
    assert abs(e[0]) > 0.5 and np.abs(e[resp.time > 2.0]).max() < 0.05


def test_loop_signals(ex41_model):
    loop = ex41_loop(ex41_model, 0.01)
    assert loop.ninputs == 0
    assert loop.output_labels[:8] == ["x1", "x2", "x3", "u", "e", "x1d", "x1d_dot", "x1d_ddot"]
    for sig in ["s1", "s2", "s3", "x2bar", "x3bar", "x2d", "x3d", "x2d_dot", "x3d_dot", "y2", "y3"]:
        assert sig in loop.output_labels
    assert loop.state_labels == [
        "plant_x1",
        "plant_x2",
        "plant_x3",
        "ftdsc_filter2_x2d",
        "ftdsc_filter3_x3d",
    ]


def test_same_loop_runs_under_input_output_response(ex41_model):
    loop = ex41_loop(ex41_model, 0.01)
    x0 = fb.initial_state(loop, plant=[0.2, 0.2, 0.2])
    t = np.linspace(0, 0.5, 101)
    stock = ct.input_output_response(
        loop, t, 0, x0, solve_ivp_method="LSODA", solve_ivp_kwargs={"rtol": 1e-6, "atol": 1e-6}
    )
    ours = fb.simulate(loop, t, x0, method="LSODA", rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ours.outputs, stock.outputs, rtol=1e-9, atol=1e-9)
    assert ours.output_labels == stock.output_labels


def test_params_change_at_simulation_time_without_rebuilding(ex41_model):
    loop = ex41_loop(ex41_model, 0.01)
    p = {"tau2": 0.005, "tau3": 0.005, "K1": 25.0}
    x0 = fb.initial_state(loop, plant=[0.2, 0.2, 0.2], params=p)
    rebuilt = fb.closed_loop(
        fb.plant(ex41_model),
        fb.ftdsc_controller(ex41_model, K=[25, 30, 30], gamma=5, tau=0.005),
        fb.sine_reference(),
    )
    np.testing.assert_allclose(x0, fb.initial_state(rebuilt, plant=[0.2, 0.2, 0.2]))
    a = fb.simulate(loop, 0.3, x0, params=p)
    b = fb.simulate(rebuilt, 0.3, x0)
    np.testing.assert_allclose(a.states, b.states, rtol=1e-12, atol=1e-12)


def test_initial_state_of_a_hand_wired_loop(ex41_model):
    """Blocks wired with ct.interconnect directly, filters not nested in a controller."""
    laws = [fb.ftdsc_law(ex41_model, i, K=10.0, gamma=1.0, alpha=0.5) for i in (1, 2, 3)]
    filters = [fb.first_order_filter(i, 0.02) for i in (2, 3)]
    loop = ct.interconnect(
        [fb.plant(ex41_model), fb.sine_reference(), *laws, *filters],
        inplist=[],
        outlist=["plant.x1", "law3.u"],
        outputs=["x1", "u"],
        ignore_outputs=["x1d_ddot", "s1", "s2", "s3"],
    )
    x0 = fb.initial_state(loop, plant=[0.5, 0.0, 0.0])
    # filters start on their inputs: x_id' = 0 at t = 0
    for block, off, u in fb.loop._leaf_blocks(loop, 0.0, x0, np.zeros(0)):
        if isinstance(block, fb.FirstOrderFilter):
            assert x0[off] == u[0]
    s1 = 0.5
    assert x0[loop.state_labels.index("filter2_x2d")] == pytest.approx(
        -10 * np.sqrt(s1) - s1 + TWO_PI
    )
    # overriding a filter state leaves it where it was put
    x0b = fb.initial_state(loop, plant=[0.5, 0.0, 0.0], states={"x2d": 0.0})
    assert x0b[loop.state_labels.index("filter2_x2d")] == 0.0
    assert x0b[loop.state_labels.index("filter3_x3d")] != x0[loop.state_labels.index("filter3_x3d")]


def test_initial_state_errors(ex41_model):
    loop = ex41_loop(ex41_model, 0.01)
    with pytest.raises(ValueError, match=r"plant must have 3 initial values"):
        fb.initial_state(loop, plant=[0.2, 0.2])
    with pytest.raises(ValueError, match="states key 'x9d' matches 0 states"):
        fb.initial_state(loop, plant=[0, 0, 0], states={"x9d": 1.0})


def test_closed_loop_rejects_a_controller_of_another_order(ex41_model, chain2):
    ctrl2 = fb.ftdsc_controller(chain2, K=1, gamma=1, tau=0.01)
    with pytest.raises(ValueError, match="plant has order 3.*built for another order"):
        fb.closed_loop(fb.plant(ex41_model), ctrl2, fb.sine_reference())


def test_closed_loop_rejects_a_reference_without_needed_signals(ex41_model):
    ctrl = fb.ftdsc_controller(ex41_model, K=1, gamma=1, tau=0.01)
    with pytest.raises(ValueError, match=r"controller needs \['x1d_dot'\]"):
        fb.closed_loop(fb.plant(ex41_model), ctrl, fb.sine_reference(order=0))
    with pytest.raises(TypeError, match="reference must be a python-control I/O system"):
        fb.closed_loop(fb.plant(ex41_model), ctrl, np.sin)
