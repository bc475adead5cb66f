import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.alignment import ParticleSwarm, StopReason, minimize_pso
from anchor.errors import AnchorValueError


def sphere(center):
    c = np.asarray(center, dtype=float)

    def f(X):
        return np.sum((X - c) ** 2, axis=1)

    return f


def rastrigin(X):
    return 10 * X.shape[1] + np.sum(X**2 - 10 * np.cos(2 * np.pi * X), axis=1)


def test_sphere_converges_to_the_known_minimum():
    res = minimize_pso(
        sphere([0.3, -0.7]),
        [-2, -2],
        [2, 2],
        particles=30,
        iterations=200,
        periodic_dims=(),
        seed=1,
        patience=50,
        tolerance=0.0,
    )
    np.testing.assert_allclose(res.x, [0.3, -0.7], atol=1e-4)
    assert res.cost < 1e-8
    assert res.evaluations == 30 * (res.iterations + 1)
    assert res.history.shape == (res.iterations + 1,)


def test_periodic_dimension_finds_a_minimum_across_the_wrap():
    # Minimum at theta = pi - 0.05, i.e. next to the seam of [-pi, pi).
    target = math.pi - 0.05

    def f(X):
        return 1.0 - np.cos(X[:, 2] - target) + X[:, 0] ** 2 + X[:, 1] ** 2

    res = minimize_pso(
        f, [-1, -1, -math.pi], [1, 1, math.pi], particles=20, iterations=150, seed=3, patience=40
    )
    diff = (res.x[2] - target + math.pi) % (2 * math.pi) - math.pi
    assert abs(diff) < 1e-3
    assert -math.pi <= res.x[2] < math.pi


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), particles=st.integers(2, 16), iterations=st.integers(0, 15))
def test_never_worse_than_the_best_initial_particle_and_history_monotone(
    seed, particles, iterations
):
    swarm = ParticleSwarm(particles=particles, iterations=iterations)
    seen = []

    def f(X):
        seen.append(X.copy())
        return rastrigin(X)

    init = np.array([[0.5, 0.5, 0.0]])
    res = swarm.minimize(
        f, [-5, -5, -math.pi], [5, 5, math.pi], periodic_dims=(2,), seed=seed, init=init
    )
    first = rastrigin(seen[0])
    assert res.initial_best_cost == pytest.approx(float(first.min()), abs=0)
    assert res.cost <= first.min()
    assert res.cost <= float(rastrigin(init)[0])
    assert np.all(np.diff(res.history) <= 0.0)
    # The reported optimum is a point that was actually evaluated with that cost.
    all_x = np.vstack(seen)
    hit = np.all(all_x == res.x, axis=1)
    assert hit.any()
    assert float(rastrigin(res.x[None, :])[0]) == res.cost


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_stays_in_bounds(seed):
    lo = np.array([-1.0, 2.0, -math.pi])
    hi = np.array([0.5, 2.5, math.pi])
    seen = []

    def f(X):
        seen.append(X.copy())
        # Optimum outside the box drives particles into the walls.
        return np.sum((X - np.array([5.0, -5.0, 0.0])) ** 2, axis=1)

    res = minimize_pso(f, lo, hi, particles=12, iterations=30, seed=seed, patience=30)
    all_x = np.vstack(seen)
    assert np.all(all_x[:, :2] >= lo[:2]) and np.all(all_x[:, :2] <= hi[:2])
    assert np.all(all_x[:, 2] >= -math.pi) and np.all(all_x[:, 2] < math.pi)
    np.testing.assert_allclose(res.x[:2], [0.5, 2.0], atol=1e-3)


def test_deterministic_per_seed_and_different_across_seeds():
    kw = dict(particles=16, iterations=40, periodic_dims=(), patience=40)
    a = minimize_pso(rastrigin, [-5, -5], [5, 5], seed=7, **kw)
    b = minimize_pso(rastrigin, [-5, -5], [5, 5], seed=7, **kw)
    c = minimize_pso(rastrigin, [-5, -5], [5, 5], seed=8, **kw)
    assert np.array_equal(a.x, b.x) and a.cost == b.cost
    assert np.array_equal(a.history, b.history)
    assert not np.array_equal(a.history, c.history)
    g1 = np.random.default_rng(5)
    g2 = np.random.default_rng(5)
    r1 = minimize_pso(rastrigin, [-5, -5], [5, 5], seed=g1, **kw)
    r2 = minimize_pso(rastrigin, [-5, -5], [5, 5], seed=g2, **kw)
    assert np.array_equal(r1.x, r2.x)


def test_stagnation_stop():
    res = minimize_pso(
        lambda X: np.zeros(X.shape[0]),
        [0, 0],
        [1, 1],
        particles=4,
        iterations=100,
        periodic_dims=(),
        seed=0,
        patience=5,
    )
    assert res.stop_reason is StopReason.STAGNATION
    assert res.iterations == 5


def test_nan_costs_count_as_infinite():
    def f(X):
        out = np.sum(X**2, axis=1)
        out[X[:, 0] < 0] = np.nan
        return out

    res = minimize_pso(f, [-1, -1], [1, 1], particles=10, iterations=30, periodic_dims=(), seed=0)
    assert math.isfinite(res.cost) and res.x[0] >= 0


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(lower=[0, 0], upper=[0, 1]),
        dict(lower=[0, 0], upper=[1, np.nan]),
        dict(lower=[0, 0], upper=[1, 1, 1]),
        dict(lower=[0, 0], upper=[1, 1], periodic_dims=(2,)),
        dict(lower=[0, 0], upper=[1, 1], init=np.zeros((3, 3))),
    ],
)
def test_bad_arguments_raise(kwargs):
    kwargs.setdefault("periodic_dims", ())
    with pytest.raises(AnchorValueError):
        minimize_pso(sphere([0, 0]), particles=2, iterations=1, seed=0, **kwargs)


def test_bad_cost_shape_and_settings_raise():
    with pytest.raises(AnchorValueError, match="shape"):
        minimize_pso(lambda X: np.zeros((X.shape[0], 2)), [0, 0], [1, 1], periodic_dims=(), seed=0)
    with pytest.raises(AnchorValueError):
        ParticleSwarm(particles=1)
    with pytest.raises(AnchorValueError):
        ParticleSwarm(velocity_clamp=0.0)
