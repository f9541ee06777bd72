"""Theorem 1: closed forms against a fixed-seed Monte-Carlo of the Appendix-A model."""

import math

import numpy as np
import pytest

from evaluation.theory import (
    SkillModel,
    closed_form_success_gain,
    closed_form_time_saving,
    compare,
    exact_capped_time_saving,
    exact_success_gain,
    laplace_transform,
    monte_carlo,
    regularized_lower_gamma,
    sample_durations,
)

# Regimes from the paper's experiments: tabletop skills 1.5-3.5 s under drop rates 0.1-0.3/s
# (Table 1), room skills 5-30 s under 0.02-0.04/s (Table 2); detectors p_d 0.9-1.0, Δt = 0.2 s (4.3).
PAPER_REGIMES = [
    SkillModel(mu=1.5, sigma=0.3, lam=0.1, p_d=0.9, dt=0.2),
    SkillModel(mu=2.5, sigma=0.5, lam=0.2, p_d=0.95, dt=0.2),
    SkillModel(mu=3.5, sigma=0.8, lam=0.3, p_d=1.0, dt=0.2),
    SkillModel(mu=5.0, sigma=1.5, lam=0.04, p_d=0.9, dt=0.2),
    SkillModel(mu=10.0, sigma=3.0, lam=0.02, p_d=0.9, dt=0.2),
    SkillModel(mu=30.0, sigma=5.0, lam=0.04, p_d=0.95, dt=0.2),
]


@pytest.mark.parametrize("model", PAPER_REGIMES, ids=lambda m: f"mu{m.mu}-lam{m.lam}")
def test_monte_carlo_matches_closed_forms_within_two_percent(model: SkillModel) -> None:
    mc = monte_carlo(model, n=1_000_000, seed=7)
    saving = closed_form_time_saving(model)
    gain = exact_success_gain(model)
    # The sample is large enough that 2% is several standard errors, so agreement is not luck.
    assert mc.time_saving_se < 0.005 * saving
    assert mc.success_gain_se < 0.005 * gain
    assert abs(mc.time_saving_s - saving) <= 0.02 * saving
    assert abs(mc.success_gain - gain) <= 0.02 * gain
    assert abs(mc.capped_time_saving_s - exact_capped_time_saving(model)) <= 0.02 * exact_capped_time_saving(model)


def test_second_order_formula_error_grows_with_lambda_mu() -> None:
    small = SkillModel(mu=1.5, sigma=0.3, lam=0.02, p_d=0.9, dt=0.2)
    large = SkillModel(mu=30.0, sigma=5.0, lam=0.04, p_d=0.9, dt=0.2)
    small_err = abs(closed_form_success_gain(small) - exact_success_gain(small)) / exact_success_gain(small)
    large_err = abs(closed_form_success_gain(large) - exact_success_gain(large)) / exact_success_gain(large)
    assert small_err < 0.001
    assert large_err > 0.3


def test_eq2_by_hand() -> None:
    m = SkillModel(mu=2.0, sigma=1.0, lam=0.5, p_d=0.8, dt=0.2)
    assert closed_form_time_saving(m) == pytest.approx(0.8 * 0.5 * 5.0 / 2 - 0.8 * 0.5 * 2.0 * 0.2)
    assert closed_form_success_gain(m) == pytest.approx(0.8 * 0.5 * 2.0 - (1.6 - 0.64) * 0.25 * 5.0 / 2)


def test_point_mass_durations() -> None:
    m = SkillModel(mu=2.0, sigma=0.0, lam=0.3, p_d=0.9, dt=0.2)
    assert np.all(sample_durations(m, 5, np.random.default_rng(0)) == 2.0)
    assert exact_success_gain(m) == pytest.approx(math.exp(-0.03 * 2) - math.exp(-0.6))
    # capped cost adds p_d λ Δt² / 2 when every skill outlasts Δt
    assert exact_capped_time_saving(m) == pytest.approx(closed_form_time_saving(m) + 0.9 * 0.3 * 0.04 / 2)


def test_gamma_laplace_transform_matches_samples() -> None:
    m = SkillModel(mu=3.0, sigma=2.0, lam=0.1, p_d=1.0, dt=0.2)
    t = sample_durations(m, 400_000, np.random.default_rng(3))
    assert t.mean() == pytest.approx(3.0, rel=0.01)
    assert t.std() == pytest.approx(2.0, rel=0.01)
    assert np.exp(-0.7 * t).mean() == pytest.approx(laplace_transform(m, 0.7), rel=0.01)


@pytest.mark.parametrize(
    ("s", "x", "expected"),
    [
        (1.0, 0.5, 1 - math.exp(-0.5)),
        (1.0, 6.0, 1 - math.exp(-6.0)),
        (2.0, 3.0, 1 - math.exp(-3.0) * (1 + 3.0)),
        (0.5, 2.0, math.erf(math.sqrt(2.0))),
    ],
)
def test_regularized_lower_gamma_closed_cases(s: float, x: float, expected: float) -> None:
    assert regularized_lower_gamma(s, x) == pytest.approx(expected, rel=1e-12)


def test_no_detection_means_no_gain() -> None:
    m = SkillModel(mu=2.0, sigma=0.5, lam=0.3, p_d=0.0, dt=0.2)
    mc = monte_carlo(m, n=10_000, seed=0)
    assert mc.time_saving_s == 0.0
    assert mc.success_gain == 0.0


def test_monte_carlo_is_reproducible_across_chunks() -> None:
    m = SkillModel(mu=2.0, sigma=0.5, lam=0.3, p_d=0.9, dt=0.2)
    assert monte_carlo(m, n=1_500_000, seed=11) == monte_carlo(m, n=1_500_000, seed=11)


def test_compare_keys() -> None:
    out = compare(SkillModel(mu=2.0, sigma=0.5, lam=0.3, p_d=0.9, dt=0.2), n=20_000, seed=1)
    for key in ("time_saving_s", "success_gain", "exact_success_gain"):
        assert key in out["closed_form"]
    for key in ("time_saving_s", "success_gain"):
        assert key in out["monte_carlo"]


@pytest.mark.parametrize("kwargs", [dict(mu=0.0), dict(sigma=-1.0), dict(p_d=1.5), dict(lam=-0.1)])
def test_invalid_parameters_name_the_field(kwargs: dict) -> None:
    params = dict(mu=2.0, sigma=0.5, lam=0.3, p_d=0.9, dt=0.2) | kwargs
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        SkillModel(**params)
