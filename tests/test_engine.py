"""The compiled evaluation gives python-control's answers, on any diagram it accepts."""

import control as ct
import numpy as np
import pytest
from flat_models import mixed_flat, mixed_loop

import ftdsc_blocks as fb
from ftdsc_blocks.engine import NotCompilable, compile_diagram


def assert_same_functions(loop, rng, n=20, scale=1.0):
    compiled = compile_diagram(loop)
    loop._update_params({})
    u = np.zeros(loop.ninputs)
    for _ in range(n):
        t, x = rng.uniform(0, 3), rng.normal(scale=scale, size=loop.nstates)
        np.testing.assert_allclose(
            compiled.rhs(t, x, u), loop._rhs(t, x, u), rtol=1e-13, atol=1e-12
        )
        np.testing.assert_allclose(
            compiled.out(t, x, u), loop._out(t, x, u), rtol=1e-13, atol=1e-12
        )


def test_library_loops_compile_to_the_same_functions(ex41_model):
    rng = np.random.default_rng(0)
    for ex in [
        fb.paper.example_41("ftdsc"),
        fb.paper.example_41("dsc"),
        fb.paper.example_42("fts"),
    ]:
        assert_same_functions(ex.loop, rng)


def test_mixed_diagram_compiles_to_the_same_functions(ex41_model):
    loop = mixed_loop(ex41_model)
    compiled = compile_diagram(loop)
    names = [leaf.sys.name for leaf in compiled.order]
    # the summing junction (feedthrough) is evaluated after what it reads
    assert names.index("sum") > max(names.index("act"), names.index("dist"))
    assert_same_functions(loop, np.random.default_rng(1))


def test_mixed_diagram_matches_its_flat_rhs(ex41_model):
    loop = mixed_loop(ex41_model)
    rng = np.random.default_rng(4)
    for _ in range(10):
        t, z = rng.uniform(0, 3), rng.normal(size=loop.nstates)
        np.testing.assert_allclose(
            compile_diagram(loop).rhs(t, z, []), mixed_flat(t, z), rtol=1e-12
        )


def test_mixed_diagram_simulates_like_input_output_response(ex41_model):
    loop = mixed_loop(ex41_model)
    x0 = fb.initial_state(loop, plant=[0.2, 0.2, 0.2], states={"dist_x[0]": 1.0})
    t = np.linspace(0, 1.0, 201)
    ours = fb.simulate(loop, t, x0)
    assert ours.engine == "compiled"
    stock = ct.input_output_response(
        loop, t, 0, x0, solve_ivp_method="LSODA", solve_ivp_kwargs={"rtol": 1e-6, "atol": 1e-6}
    )
    np.testing.assert_allclose(ours.outputs, stock.outputs, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours.states, stock.states, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("controller", ["ftdsc", "dsc"])
def test_compiled_and_python_control_engines_agree(controller):
    ex = fb.paper.example_41(controller, 0.005, horizon=1.0)
    a = ex.simulate(engine="compiled")
    b = ex.simulate(engine="python-control")
    assert (a.engine, b.engine) == ("compiled", "python-control")
    np.testing.assert_allclose(a.outputs, b.outputs, rtol=1e-10, atol=1e-10)
    assert a.nfev == b.nfev


def test_user_block_with_state_and_feedthrough_is_ordered_after_its_inputs():
    """A stateful user block whose output reads its input (found by probing)."""
    lead = ct.nlsys(
        lambda t, x, u, p: np.array([-x[0] + u[0]]),
        lambda t, x, u, p: np.array([x[0] + 2.0 * u[0]]),
        states=1,
        inputs=["e"],
        outputs=["v"],
        name="lead",
    )
    gain = ct.nlsys(
        None, lambda t, x, u, p: np.array([-u[0]]), inputs=["x1"], outputs=["e"], name="gain"
    )
    plant = fb.plant(fb.StrictFeedbackModel(order=1))
    plant.update_names(inputs=["v"])
    loop = ct.interconnect([plant, gain, lead], inplist=[], outlist=["plant.x1"], outputs=["x1"])
    names = [leaf.sys.name for leaf in compile_diagram(loop).order]
    assert names.index("lead") > names.index("gain")
    assert_same_functions(loop, np.random.default_rng(2))


def test_algebraic_loop_is_refused_and_auto_falls_back():
    a = ct.nlsys(
        None, lambda t, x, u, p: np.array([0.5 * u[0]]), inputs=["b"], outputs=["a"], name="A"
    )
    b = ct.nlsys(
        None, lambda t, x, u, p: np.array([0.5 * u[0] + 1.0]), inputs=["a"], outputs=["b"], name="B"
    )
    plant = fb.plant(fb.StrictFeedbackModel(order=1))
    plant.update_names(inputs=["a"])
    loop = ct.interconnect([plant, a, b], inplist=[], outlist=["plant.x1"], outputs=["x1"])
    with pytest.raises(NotCompilable, match="algebraic loop among blocks"):
        compile_diagram(loop)
    with pytest.raises(NotCompilable):
        fb.simulate(loop, 1.0, [0.0], engine="compiled")
    with pytest.raises(RuntimeError, match="algebraic loop"):  # python-control's own verdict
        fb.simulate(loop, 1.0, [0.0], engine="auto")


def test_unknown_engine_is_an_error(chain2):
    loop = fb.paper.example_42("ftdsc").loop
    with pytest.raises(ValueError, match="engine must be one of"):
        fb.simulate(loop, 1.0, np.zeros(3), engine="fast")


def test_compiled_diagrams_do_not_keep_their_loops_alive():
    """The cache is keyed weakly by loop; a cached value must not refer back to its key."""
    import gc

    from ftdsc_blocks import simulation

    gc.collect()
    before = len(simulation._COMPILED)
    for _ in range(3):
        ex = fb.paper.example_42("ftdsc", horizon=0.1)
        ex.simulate()
    del ex
    gc.collect()
    assert len(simulation._COMPILED) == before
