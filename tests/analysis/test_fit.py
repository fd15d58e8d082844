"""Scaling fit and asymmetry factors on synthetic escape data with a known truth.

Synthetic data: at each ``theta`` the escape times are exponential with mean
``T = Z exp(S/theta)``; the estimator is the exponential MLE ``T_hat = mean`` with standard
error ``T_hat / sqrt(n)`` (what the simulator reports without censoring).
"""

import math

import numpy as np
import pytest

from escape.fit import fit_scaling, gamma_S, gamma_T, gamma_T_from_fits

DU = 0.0017
S_TRUE = 1.1 * DU
Z_TRUE = 30.0
THETA = DU / np.linspace(2.0, 6.0, 6)


def _synthetic(rng, n_events, *, sum_only=False, S=S_TRUE, Z=Z_TRUE, theta=THETA):
    T = Z * np.exp(S / theta)
    if sum_only:
        # The sum of n exponential times of mean T is Gamma(n, T): the same T_hat, drawn cheaply.
        t_hat = rng.gamma(n_events, T) / n_events
    else:
        t_hat = np.array([rng.exponential(Ti, n_events).mean() for Ti in T])
    return t_hat, t_hat / np.sqrt(n_events)


def test_recovers_S_and_Z_from_exponential_samples():
    rng = np.random.default_rng(1)
    t_hat, err = _synthetic(rng, 20000)
    f = fit_scaling(THETA, t_hat, err)
    # Relative error of log T per point is 1/sqrt(20000) = 0.707 %; the six DeltaU/theta
    # values 2, 2.8, ..., 6 have sum((u - 4)^2) = 11.2, so S_err/DeltaU = 0.00707/sqrt(11.2)
    # = 0.00211 (up to the 1/sqrt(n) spread of the estimated errors, < 1 %).
    assert f.S_err / DU == pytest.approx(0.00707 / math.sqrt(11.2), rel=0.02)
    assert abs(f.S - S_TRUE) < 4 * f.S_err
    assert abs(f.logZ - math.log(Z_TRUE)) < 4 * f.logZ_err
    assert f.n == 6 and f.dof == 4
    assert 0.0 <= f.p_value <= 1.0
    assert f.T(THETA[2]) == pytest.approx(Z_TRUE * math.exp(S_TRUE / THETA[2]), rel=0.03)


def test_exact_line_and_hand_computed_errors():
    # Noise-free points on the line: the fit is exact and chi2 = 0; errors from the normal
    # equations computed by hand for two points: slope error = sqrt(s1^2 + s2^2) / |x1 - x2|.
    th = np.array([DU / 2, DU / 4])
    T = Z_TRUE * np.exp(S_TRUE / th)
    sig = np.array([0.01, 0.02])
    f = fit_scaling(th, T, sig * T)
    assert f.S == pytest.approx(S_TRUE, rel=1e-10)
    assert f.logZ == pytest.approx(math.log(Z_TRUE), rel=1e-10)
    assert f.chi2 == pytest.approx(0.0, abs=1e-16)
    assert f.dof == 0 and math.isnan(f.p_value)
    x = 1 / th
    assert f.S_err == pytest.approx(math.hypot(*sig) / abs(x[0] - x[1]), rel=1e-10)


def test_error_bars_cover_truth_at_stated_rate():
    """400 replicas: the 1-sigma intervals of S and log Z cover the truth ~68.3 % of the time.

    Binomial standard deviation of the coverage is sqrt(0.683 * 0.317 / 400) = 0.023; the
    tolerance is 3 of those (0.07). chi2 should be chi2(dof = 4): its mean 4 +- 3 sqrt(8/400),
    and the p-values uniform: 5 % below 0.05 +- 3 sqrt(0.05 * 0.95 / 400) = 0.033.
    """
    rng = np.random.default_rng(2)
    n_rep = 400
    cover_S = cover_Z = cover_S2 = 0
    chi2 = np.empty(n_rep)
    pvals = np.empty(n_rep)
    for k in range(n_rep):
        t_hat, err = _synthetic(rng, 2000, sum_only=True)
        f = fit_scaling(THETA, t_hat, err)
        cover_S += abs(f.S - S_TRUE) < f.S_err
        cover_S2 += abs(f.S - S_TRUE) < 2 * f.S_err
        cover_Z += abs(f.logZ - math.log(Z_TRUE)) < f.logZ_err
        chi2[k], pvals[k] = f.chi2, f.p_value
    tol = 3 * math.sqrt(0.683 * 0.317 / n_rep)
    assert abs(cover_S / n_rep - 0.683) < tol
    assert abs(cover_Z / n_rep - 0.683) < tol
    assert abs(cover_S2 / n_rep - 0.954) < 3 * math.sqrt(0.954 * 0.046 / n_rep)
    assert abs(chi2.mean() - 4.0) < 3 * math.sqrt(8.0 / n_rep)
    assert abs(np.mean(pvals < 0.05) - 0.05) < 3 * math.sqrt(0.05 * 0.95 / n_rep)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="at least 2"):
        fit_scaling([DU], [1.0], [0.1])
    with pytest.raises(ValueError, match="T_err"):
        fit_scaling(THETA[:2], [1.0, 2.0], [0.1, 0.0])
    with pytest.raises(ValueError, match="equal"):
        fit_scaling([DU, DU], [1.0, 2.0], [0.1, 0.1])
    with pytest.raises(ValueError, match="one length"):
        fit_scaling(THETA, [1.0, 2.0], [0.1, 0.1])


def test_gamma_values():
    assert gamma_T(3.0, 0.0, 2.0, 0.0) == (0.5, 0.0)
    g, e = gamma_S(1.0e-3, 0.0, 1.2e-3, 0.0, 4.0e-4)
    assert g == pytest.approx(math.exp(-0.5) - 1.0, rel=1e-14) and e == 0.0


@pytest.mark.parametrize("rel", [0.01, 0.03])
def test_gamma_error_propagation_matches_monte_carlo(rel):
    """First-order propagated errors agree with the spread of Monte Carlo draws.

    With 1-3 % input errors the first-order formula is accurate to O(rel) ~ 3 %; the Monte
    Carlo standard deviation of 200,000 draws has a relative error of 1/sqrt(2 * 2e5) = 0.16 %.
    Tolerance 5 %.
    """
    rng = np.random.default_rng(3)
    m = 200_000
    Tp, Tm = 2.5e3, 1.5e3
    g0, e = gamma_T(Tp, rel * Tp, Tm, rel * Tm)
    draws = (Tp * (1 + rel * rng.standard_normal(m))) / (Tm * (1 + rel * rng.standard_normal(m))) - 1
    assert e == pytest.approx(np.std(draws), rel=0.05)
    assert g0 == pytest.approx(np.median(draws), abs=0.1 * e)

    theta = 4.2e-4
    Sp, Sm = 0.9 * DU, 1.1 * DU
    sp, sm = 0.1 * rel * DU, 0.15 * rel * DU  # exponent error sqrt(sp^2 + sm^2)/theta: 0.7-2 %
    g0, e = gamma_S(Sp, sp, Sm, sm, theta)
    draws = np.exp((Sp + sp * rng.standard_normal(m) - Sm - sm * rng.standard_normal(m)) / theta) - 1
    assert e == pytest.approx(np.std(draws), rel=0.05)


def test_gamma_T_from_fits_equals_direct_ratio_on_exact_lines():
    th = THETA
    Tp = 20.0 * np.exp(0.9 * DU / th)
    Tm = 40.0 * np.exp(1.1 * DU / th)
    fp = fit_scaling(th, Tp, 0.01 * Tp)
    fm = fit_scaling(th, Tm, 0.01 * Tm)
    g, e = gamma_T_from_fits(fp, fm, th[3])
    assert g == pytest.approx(Tp[3] / Tm[3] - 1, rel=1e-9)
    # Interpolated log T is better known than one point's 1 %: e / (1 + g) < sqrt(2) * 1 %.
    assert 0 < e / (1 + g) < math.sqrt(2) * 0.01
