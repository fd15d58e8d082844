"""The censoring-aware estimator ``censored_exponential_mle`` on synthetic renewal data.

Synthetic data, as the simulator produces them: every particle runs for the same budget ``L``;
its escape times are i.i.d. exponential with mean ``T`` and it restarts after each escape
(renewal), so at the stop it is in flight (censored). Simulated with NumPy, particle by particle.

Theory used for the expected values:

- Exponential renewal is a Poisson process: the escapes of a replica with ``P`` particles are
  ``N ~ Poisson(mu)``, ``mu = P L / T``. The MLE ``T_hat = P L / N`` has relative bias
  ``E[1/N] mu - 1 = 1/mu + O(mu^-2)`` and relative spread ``1/sqrt(mu)``.
- The plain mean of the completed times is ``sum_i S_i / N`` with ``S_i = L - A_i`` the time of
  particle i's last escape; the age ``A_i = min(E, L)``, ``E ~ Exp(T)``, has mean
  ``T (1 - exp(-L/T))``. So the naive mean tends to ``T [1 - (T/L)(1 - exp(-L/T))]``: 43 % low
  at ``L = 2 T``, 9.9 % low at ``L = 10 T``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from escape.fit import censored_exponential_mle

T_TRUE = 37.5  # any positive value; in model time units


def renewal(rng: np.random.Generator, T: float, L: float, shape,
            lag: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exponential renewal per particle up to the budget ``L``.

    Returns the number of completed escapes and the sum of the completed times per particle
    (arrays of ``shape``). Each round draws the next waiting time of every particle still
    running; a particle stops at its first waiting time that would end past ``L``. ``lag``
    adds a fixed start-up time to every waiting time (``lag + Exp(T)``).
    """
    size = int(np.prod(shape))
    clock = np.zeros(size)
    count = np.zeros(size, dtype=np.int64)
    done_sum = np.zeros(size)
    active = np.arange(size)
    while active.size:
        wait = lag + rng.exponential(T, active.size)
        fits = clock[active] + wait <= L
        hit = active[fits]
        clock[hit] += wait[fits]
        done_sum[hit] += wait[fits]
        count[hit] += 1
        active = hit
    return count.reshape(shape), done_sum.reshape(shape)


def replicas(seed: int, L_over_T: float, particles: int, n_rep: int):
    rng = np.random.default_rng(seed)
    L = L_over_T * T_TRUE
    count, done_sum = renewal(rng, T_TRUE, L, (n_rep, particles))
    n = count.sum(axis=1)
    assert n.min() > 0
    est = np.array([censored_exponential_mle(particles * L, int(k)) for k in n])
    naive = done_sum.sum(axis=1) / n
    return n, est[:, 0], est[:, 1], naive


@pytest.mark.parametrize("L_over_T", [0.5, 2.0, 10.0])
def test_mle_is_unbiased_and_naive_mean_is_low_by_theory(L_over_T):
    # ~4000 escapes per replica, 400 replicas: the replica mean of T_hat has a relative error
    # 1/sqrt(1.6e6) = 7.9e-4, while the MLE's own bias 1/mu = 2.5e-4 is 0.3 of that.
    particles = int(round(4000 / L_over_T))
    n_rep = 400
    n, t_hat, err, naive = replicas(1234 + int(10 * L_over_T), L_over_T, particles, n_rep)
    mu = particles * L_over_T

    # Renewal of exponential times is Poisson: the count has mean and variance mu.
    assert n.mean() == pytest.approx(mu, abs=4 * math.sqrt(mu / n_rep))

    mean = t_hat.mean()
    se = t_hat.std(ddof=1) / math.sqrt(n_rep)
    assert abs(mean - T_TRUE * (1 + 1 / mu)) < 3 * se, (mean, se)
    assert abs(mean - T_TRUE) < 3 * se + T_TRUE / mu
    # The reported stderr is the spread of T_hat across replicas (10 % covers the sampling
    # error of a standard deviation from 400 replicas, 3.5 %, three times).
    assert t_hat.std(ddof=1) == pytest.approx(err.mean(), rel=0.10)
    assert err.mean() == pytest.approx(T_TRUE / math.sqrt(mu), rel=0.01)

    # The plain mean of completed times is biased low by T (T/L)(1 - exp(-L/T)).
    expected = T_TRUE * (1 - (1 - math.exp(-L_over_T)) / L_over_T)
    naive_se = naive.std(ddof=1) / math.sqrt(n_rep)
    assert abs(naive.mean() - expected) < 3 * naive_se + T_TRUE / mu, (naive.mean(), expected)
    # ... and that bias is far outside the statistical error (the test can tell them apart).
    assert T_TRUE - naive.mean() > 20 * naive_se


def test_stderr_coverage():
    # 2000 replicas of ~1000 escapes each (L = 2 T): the fraction within 1 and 2 standard
    # errors of the truth must be 68.27 % and 95.45 %, within 3 binomial sigmas
    # (3.1 % and 1.4 %).
    n_rep = 2000
    n, t_hat, err, _ = replicas(99, 2.0, 500, n_rep)
    z = np.abs(t_hat - T_TRUE) / err
    for k, p in ((1, 0.6827), (2, 0.9545)):
        frac = np.mean(z < k)
        assert abs(frac - p) < 3 * math.sqrt(p * (1 - p) / n_rep), (k, frac)


def test_startup_lag_biases_the_mle_high_as_renewal_theory_says():
    # Escape times lag + Exp(T0) (a start-up transient after every restart), mean mu, variance
    # T0^2. Renewal theory: E N(L) = L/mu + (sigma^2/mu^2 - 1)/2 + o(1), so the MLE tends to
    # mu / (1 - b), b = (mu^2 - sigma^2) / (2 mu L) ~ lag / L: the size of bias the driver avoids
    # by running every particle long past the transient (DESIGN section 2). With lag = 0.3 mu
    # and L = 10 mu, b = 2.55 %, 30 standard errors of the replica mean.
    mu = T_TRUE
    lag, T0 = 0.3 * mu, 0.7 * mu
    L = 10 * mu
    n_rep, particles = 400, 400
    rng = np.random.default_rng(7)
    count, _ = renewal(rng, T0, L, (n_rep, particles), lag=lag)
    n = count.sum(axis=1)
    t_hat = np.array([censored_exponential_mle(particles * L, int(k))[0] for k in n])
    se = t_hat.std(ddof=1) / math.sqrt(n_rep)
    b = (mu**2 - T0**2) / (2 * mu * L)
    assert abs(t_hat.mean() - mu / (1 - b)) < 3 * se + mu / n.mean(), (t_hat.mean() / mu, 1 / (1 - b))
    assert t_hat.mean() - mu > 20 * se


def test_estimator_edge_cases():
    assert censored_exponential_mle(100.0, 4) == (25.0, 12.5)
    assert censored_exponential_mle(10.0, 0) == (math.inf, math.inf)
    for bad in ((-1.0, 3), (math.nan, 3), (math.inf, 3), (1.0, -1)):
        with pytest.raises(ValueError):
            censored_exponential_mle(*bad)
