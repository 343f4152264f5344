"""Flat right-hand sides of the benchmark's loops, written by hand from SPEC.md.

The baseline `speed.py` measures the library against: each loop's equations
typed out as one function with `math` on floats, the way a competent person
writes a right-hand side for `scipy.integrate.solve_ivp` without any library:
the state unpacked with ``x.tolist()``, the control law inline, a list
returned. Nothing here imports the library, so that a mistake in it cannot
hide in both.

Each factory returns a `Flat`:

- ``rhs(t, x)``: the closed loop's derivative, states in the loop's order
  (plant ``x1..xn``, then filter states ``x2d..xnd``);
- ``outputs(times, y)``: the control ``u`` and the tracking error
  ``e = x1 - x1d`` at every report time, from a solution ``y`` (states x
  times), by the same scalar code as ``rhs``, in a plain loop;
- ``x0(plant)``: the full initial state, each filter started on its input,
  ``x_id(0) = x̄_i(0)``, computed stage by stage (then ``x_id'(0) = 0``).

The equations (SPEC.md sections 3, 5, 6): surfaces ``s1 = x1 - x1d``,
``s_i = x_i - x_id``; FTDSC virtual controls
``x̄_{i+1} = -f_i^0 - K_i sig(s_i, α) - γ_i s_i + x_id'`` (``x1d'`` for i = 1)
and ``u`` the same at i = n; filters ``x_id' = (x̄_i - x_id) / τ_i``; DSC the
same with ``K_i s_i`` as the only feedback; ``sig(s, a) = |s|^a sgn(s)``,
written inline as ``copysign(abs(s) ** a, s)`` (0 at s = 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

TWO_PI = 2.0 * math.pi


class Flat(NamedTuple):
    """A hand-written loop: right-hand side, output loop and initial state."""

    rhs: Callable  # rhs(t, x) -> list
    outputs: Callable  # outputs(times, y) -> (u, e), lists over the report times
    x0: Callable  # x0(plant) -> list, the full initial state


def _ex41(law: Callable, x0: Callable) -> Flat:
    """Example 4.1's plant closed by ``law(t, x1, x2, x3, x2d, x3d) -> (u, x2d', x3d', e)``."""
    sin = math.sin

    def rhs(t, x):
        x1, x2, x3, x2d, x3d = x.tolist()
        u, x2d_dot, x3d_dot, _ = law(t, x1, x2, x3, x2d, x3d)
        return [x2 + x1 * x1 * sin(x1), x3, u, x2d_dot, x3d_dot]

    def outputs(times, y):
        us, es = [], []
        for t, (x1, x2, x3, x2d, x3d) in zip(times.tolist(), y.T.tolist()):
            u, _, _, e = law(t, x1, x2, x3, x2d, x3d)
            us.append(u)
            es.append(e)
        return us, es

    return Flat(rhs, outputs, x0)


def ex41_ftdsc(K=(20.0, 30.0, 30.0), gamma=(5.0, 5.0, 5.0), alpha=0.7, tau=0.01) -> Flat:
    """Example 4.1 under FTDSC: x1' = x2 + x1² sin x1, x2' = x3, x3' = u; x1d = sin(2πt).

    States (x1, x2, x3, x2d, x3d); τ2 = τ3 = ``tau``.
    """
    K1, K2, K3 = K
    g1, g2, g3 = gamma
    a, tau2, tau3, w = alpha, tau, tau, TWO_PI
    sin, cos, copysign = math.sin, math.cos, math.copysign

    def law(t, x1, x2, x3, x2d, x3d):
        wt = w * t
        s1 = x1 - sin(wt)
        x2bar = -K1 * copysign(abs(s1) ** a, s1) - g1 * s1 + w * cos(wt)
        x2d_dot = (x2bar - x2d) / tau2
        s2 = x2 - x2d
        x3bar = -K2 * copysign(abs(s2) ** a, s2) - g2 * s2 + x2d_dot
        x3d_dot = (x3bar - x3d) / tau3
        s3 = x3 - x3d
        u = -K3 * copysign(abs(s3) ** a, s3) - g3 * s3 + x3d_dot
        return u, x2d_dot, x3d_dot, s1

    def x0(plant):
        x1, x2, x3 = plant
        s1 = x1  # x1d(0) = 0, x1d'(0) = 2π
        x2d = -K1 * copysign(abs(s1) ** a, s1) - g1 * s1 + w
        s2 = x2 - x2d  # x2d'(0) = 0
        x3d = -K2 * copysign(abs(s2) ** a, s2) - g2 * s2
        return [x1, x2, x3, x2d, x3d]

    return _ex41(law, x0)


def ex41_dsc(K=(40.0, 40.0, 60.0), tau=0.01) -> Flat:
    """Example 4.1's plant and reference under DSC (linear surface feedback)."""
    K1, K2, K3 = K
    tau2, tau3, w = tau, tau, TWO_PI
    sin, cos = math.sin, math.cos

    def law(t, x1, x2, x3, x2d, x3d):
        wt = w * t
        s1 = x1 - sin(wt)
        x2d_dot = (-K1 * s1 + w * cos(wt) - x2d) / tau2
        x3d_dot = (-K2 * (x2 - x2d) + x2d_dot - x3d) / tau3
        u = -K3 * (x3 - x3d) + x3d_dot
        return u, x2d_dot, x3d_dot, s1

    def x0(plant):
        x1, x2, x3 = plant
        x2d = -K1 * x1 + w
        x3d = -K2 * (x2 - x2d)
        return [x1, x2, x3, x2d, x3d]

    return _ex41(law, x0)


def ex42_ftdsc(K=(1.0, 10.0), gamma=(1.0, 50.0), alpha=0.8, tau=0.01) -> Flat:
    """Example 4.2 under FTDSC: the double integrator regulated to the origin (x1d = 0).

    States (x1, x2, x2d).
    """
    K1, K2 = K
    g1, g2 = gamma
    a, tau2 = alpha, tau
    copysign = math.copysign

    def law(x1, x2, x2d):
        x2d_dot = (-K1 * copysign(abs(x1) ** a, x1) - g1 * x1 - x2d) / tau2
        s2 = x2 - x2d
        return -K2 * copysign(abs(s2) ** a, s2) - g2 * s2 + x2d_dot, x2d_dot

    def rhs(t, x):
        x1, x2, x2d = x.tolist()
        u, x2d_dot = law(x1, x2, x2d)
        return [x2, u, x2d_dot]

    def outputs(times, y):
        us, es = [], []
        for x1, x2, x2d in y.T.tolist():
            us.append(law(x1, x2, x2d)[0])
            es.append(x1)
        return us, es

    def x0(plant):
        x1, x2 = plant
        return [x1, x2, -K1 * copysign(abs(x1) ** a, x1) - g1 * x1]

    return Flat(rhs, outputs, x0)


def ex42_fts() -> Flat:
    """Example 4.2 under FTS, eq. (50): u = -1.5 sig(sig(x2, 5/3) + 0.15 x1, 1/5)."""
    copysign = math.copysign
    p1, p2 = 5.0 / 3.0, 1.0 / 5.0

    def control(x1, x2):
        v = copysign(abs(x2) ** p1, x2) + 0.15 * x1
        return -1.5 * copysign(abs(v) ** p2, v)

    def rhs(t, x):
        x1, x2 = x.tolist()
        return [x2, control(x1, x2)]

    def outputs(times, y):
        us, es = [], []
        for x1, x2 in y.T.tolist():
            us.append(control(x1, x2))
            es.append(x1)
        return us, es

    def x0(plant):
        return list(plant)

    return Flat(rhs, outputs, x0)


def fourth_order() -> Flat:
    """The order-4 loop of ``tests/flat_models.fourth_order()``, typed out.

    Plant x_i' = x_{i+1} + f_i^0 + Δf_i (x5 = u) with
    f^0 = (0.5 sin x1, 0.2 x1 x2, -0.5 x3 + x1², 0.1 x1 x4 + cos x2 - 1),
    Δf2 = 0.3 x2 cos x1, Δf4 = 0.2 sin x3; FTDSC with K = (5, 6, 7, 8),
    α = 0.8, τ = (0.02, 0.03, 0.04), γ3 = 2 and the other γ_i from the
    bounds ρ2 = 0.3 |x2|, ρ4 = 0.2 (ρ1 = ρ3 = 0) with ε = 0.5:
    γ_i = ρ_i² / (2ε) + 3/2. Reference x1d = 0.5 sin t + 0.2.
    States (x1, x2, x3, x4, x2d, x3d, x4d).
    """
    K1, K2, K3, K4 = 5.0, 6.0, 7.0, 8.0
    a, eps = 0.8, 0.5
    tau2, tau3, tau4 = 0.02, 0.03, 0.04
    g1 = 0.0 / (2.0 * eps) + 1.5
    g3 = 2.0
    g4 = 0.2 * 0.2 / (2.0 * eps) + 1.5
    sin, cos, copysign = math.sin, math.cos, math.copysign

    def law(t, x1, x2, x3, x4, x2d, x3d, x4d):
        f1 = 0.5 * sin(x1)
        f2 = 0.2 * x1 * x2
        f3 = -0.5 * x3 + x1 * x1
        f4 = 0.1 * x1 * x4 + cos(x2) - 1.0
        s1 = x1 - (0.5 * sin(t) + 0.2)
        x2bar = -f1 - K1 * copysign(abs(s1) ** a, s1) - g1 * s1 + 0.5 * cos(t)
        x2d_dot = (x2bar - x2d) / tau2
        s2 = x2 - x2d
        r2 = 0.3 * abs(x2)
        g2 = r2 * r2 / (2.0 * eps) + 1.5
        x3bar = -f2 - K2 * copysign(abs(s2) ** a, s2) - g2 * s2 + x2d_dot
        x3d_dot = (x3bar - x3d) / tau3
        s3 = x3 - x3d
        x4bar = -f3 - K3 * copysign(abs(s3) ** a, s3) - g3 * s3 + x3d_dot
        x4d_dot = (x4bar - x4d) / tau4
        s4 = x4 - x4d
        u = -f4 - K4 * copysign(abs(s4) ** a, s4) - g4 * s4 + x4d_dot
        return u, x2d_dot, x3d_dot, x4d_dot, s1, f1, f2, f3, f4

    def rhs(t, x):
        x1, x2, x3, x4, x2d, x3d, x4d = xl = x.tolist()
        u, x2d_dot, x3d_dot, x4d_dot, _, f1, f2, f3, f4 = law(t, *xl)
        return [
            x2 + f1,
            x3 + f2 + 0.3 * x2 * cos(x1),
            x4 + f3,
            u + f4 + 0.2 * sin(x3),
            x2d_dot,
            x3d_dot,
            x4d_dot,
        ]

    def outputs(times, y):
        us, es = [], []
        for t, xl in zip(times.tolist(), y.T.tolist()):
            out = law(t, *xl)
            us.append(out[0])
            es.append(out[4])
        return us, es

    def x0(plant):
        x1, x2, x3, x4 = plant
        s1 = x1 - 0.2  # t = 0: x1d = 0.2, x1d' = 0.5
        x2d = -0.5 * sin(x1) - K1 * copysign(abs(s1) ** a, s1) - g1 * s1 + 0.5
        s2 = x2 - x2d  # each filter derivative is 0 at t = 0
        r2 = 0.3 * abs(x2)
        g2 = r2 * r2 / (2.0 * eps) + 1.5
        x3d = -0.2 * x1 * x2 - K2 * copysign(abs(s2) ** a, s2) - g2 * s2
        s3 = x3 - x3d
        x4d = -(-0.5 * x3 + x1 * x1) - K3 * copysign(abs(s3) ** a, s3) - g3 * s3
        return [x1, x2, x3, x4, x2d, x3d, x4d]

    return Flat(rhs, outputs, x0)


def _per_step(value, count: int) -> tuple:
    if isinstance(value, Sequence):
        if len(value) != count:
            raise ValueError(f"expected {count} values, got {len(value)}")
        return tuple(float(v) for v in value)
    return (float(value),) * count


def chain_ftdsc(n: int, K=2.0, gamma=1.0, alpha=0.8, tau=0.02) -> Flat:
    """FTDSC on a chain of n integrators (x_i' = x_{i+1}, x_n' = u), x1d = sin t.

    A natural loop over the steps. ``K``, ``gamma``: one value or n;
    ``tau``: one value or n - 1 (τ2..τn). States (x1..xn, x2d..xnd).
    """
    if n < 2:
        raise ValueError("an FTDSC chain needs n >= 2")
    Ks, gs, taus = _per_step(K, n), _per_step(gamma, n), _per_step(tau, n - 1)
    K1, g1, a = Ks[0], gs[0], alpha
    steps = tuple(zip(Ks[1:], gs[1:], taus))  # (K_i, γ_i, τ_i) for i = 2..n
    sin, cos, copysign = math.sin, math.cos, math.copysign

    def law(t, xl):
        """u, the filter derivatives x2d'..xnd' and e, from the list of states."""
        e = s = xl[0] - sin(t)
        bar = -K1 * copysign(abs(s) ** a, s) - g1 * s + cos(t)
        dots = []
        for xi, xd, (Ki, gi, taui) in zip(xl[1:n], xl[n:], steps):
            dot = (bar - xd) / taui
            dots.append(dot)
            s = xi - xd
            bar = -Ki * copysign(abs(s) ** a, s) - gi * s + dot
        return bar, dots, e

    def rhs(t, x):
        xl = x.tolist()
        u, dots, _ = law(t, xl)
        dx = xl[1:n]
        dx.append(u)
        dx += dots
        return dx

    def outputs(times, y):
        us, es = [], []
        for t, xl in zip(times.tolist(), y.T.tolist()):
            u, _, e = law(t, xl)
            us.append(u)
            es.append(e)
        return us, es

    def x0(plant):
        plant = [float(v) for v in plant]
        s = plant[0]  # t = 0: x1d = 0, x1d' = 1
        bar = -K1 * copysign(abs(s) ** a, s) - g1 * s + 1.0
        filters = []
        for xi, (Ki, gi, _) in zip(plant[1:], steps):
            filters.append(bar)  # x_id(0) = x̄_i(0), so x_id'(0) = 0
            s = xi - bar
            bar = -Ki * copysign(abs(s) ** a, s) - gi * s
        return plant + filters

    return Flat(rhs, outputs, x0)
