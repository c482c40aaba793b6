import numpy as np
import pytest
from snp_host.orchestrator.experiments.stats import (
    betainc,
    brown_forsythe,
    f_upper_p,
    mann_whitney,
    stratified_brown_forsythe,
    t_two_sided_p,
    welch_t,
)


@pytest.mark.parametrize("t, dof, p", [(2.228, 10, 0.05), (2.086, 20, 0.05), (1.96, 1e6, 0.05),
                                       (3.169, 10, 0.01), (0.0, 5, 1.0)])
def test_t_p_values_match_tables(t, dof, p):
    assert t_two_sided_p(t, dof) == pytest.approx(p, abs=2e-4)


@pytest.mark.parametrize("f, d1, d2, p", [(4.35, 1, 20, 0.05), (3.49, 2, 20, 0.05), (8.10, 1, 20, 0.01)])
def test_f_p_values_match_tables(f, d1, d2, p):
    assert f_upper_p(f, d1, d2) == pytest.approx(p, abs=3e-4)


def test_betainc_symmetry_and_bounds():
    for a, b, x in [(0.5, 0.5, 0.3), (2.0, 5.0, 0.1), (10.0, 3.0, 0.8)]:
        assert betainc(a, b, x) == pytest.approx(1.0 - betainc(b, a, 1.0 - x), abs=1e-10)
    assert betainc(2, 3, 0.0) == 0.0 and betainc(2, 3, 1.0) == 1.0


def test_tests_detect_what_they_should_and_not_what_they_should_not():
    rng = np.random.default_rng(7)
    a, b, c = rng.normal(0, 1, 80), rng.normal(0, 2.5, 80), rng.normal(0, 1, 80)
    assert brown_forsythe(a, b).p < 0.001 and brown_forsythe(a, c).p > 0.05
    assert welch_t(a, c + 1.0).p < 0.001 and welch_t(a, c).p > 0.05
    assert mann_whitney(a, c + 1.0).p < 0.001 and mann_whitney(a, c).p > 0.05
    assert np.isnan(brown_forsythe(a[:2], b[:2]).p)  # n = 2 is degenerate, not significant


def test_pooled_brown_forsythe_compares_spread_within_strata_not_across_them():
    rng = np.random.default_rng(11)
    # Same spread in both groups, very different means per stratum: nothing to find.
    same = [(rng.normal(m, 1, 20), rng.normal(m + 5, 1, 20)) for m in (0.0, 10.0, 30.0)]
    assert stratified_brown_forsythe(same).p > 0.05
    # Spread 2 against 1 in every stratum, whatever the stratum's mean: pooled, it shows.
    wider = [(rng.normal(m, 2.0, 30), rng.normal(m, 1, 30)) for m in (0.0, 10.0, 30.0)]
    assert stratified_brown_forsythe(wider).p < 0.001
    assert np.isnan(stratified_brown_forsythe([(np.ones(2), np.ones(2))]).p)


def test_relative_brown_forsythe_compares_spread_relative_to_size():
    rng = np.random.default_rng(5)
    # The same coefficient of variation (0.3) at means 1 and 3: the absolute test sees the
    # larger group's spread, the relative one finds nothing.
    same_cv = [(rng.normal(1.0 * m, 0.3 * m, 40), rng.normal(3.0 * m, 0.9 * m, 40)) for m in (1.0, 2.0)]
    assert stratified_brown_forsythe(same_cv).p < 0.001
    assert stratified_brown_forsythe(same_cv, relative=True).p > 0.05
    # CV 0.5 against 0.2 at the same mean: found either way.
    wider = [(rng.normal(m, 0.5 * m, 40), rng.normal(m, 0.2 * m, 40)) for m in (2.0, 4.0)]
    assert stratified_brown_forsythe(wider, relative=True).p < 0.001
    # A cell whose median is zero has no relative spread.
    assert np.isnan(stratified_brown_forsythe([(np.zeros(5), np.ones(5))], relative=True).p)
