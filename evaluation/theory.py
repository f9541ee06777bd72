"""Theorem 1 (paper 4.4, Appendix A): closed forms beside a Monte-Carlo simulation of its model.

The model of Appendix A: a skill lasts a random time t with mean μ and standard deviation σ;
misalignments arrive as a Poisson process of rate λ during [0, t] (eq. 1/4), so given their
number M they sit uniformly on [0, t] (Lemma 1, eq. 7); each is detected with probability p_d,
Δt after it occurs.

Time saving (eq. 10-12). A misalignment at s left undetected wastes the rest of the skill,
t − s; a detected one costs the detector's reaction time Δt instead. The saving of one skill is
Σ_{detected i} ((t − s_i) − Δt), whose expectation is eq. (2) exactly, for any distribution of t.
That accounting charges Δt even when the skill would have ended sooner (t − s_i < Δt); with the
cost capped at min(Δt, t − s_i) the expectation is p_d λ E[(t − Δt)₊²] / 2, which is eq. (2)
plus p_d λ Δt² / 2 when t ≥ Δt always. Both are reported.

Success gain (eq. 3, 13-14). A critical misalignment fails the skill unless it is detected:
without detection the skill succeeds with probability E[e^{−λt}], with detection (undetected
misalignments are a thinned Poisson process of rate λ(1 − p_d)) with E[e^{−λ(1 − p_d)t}]. The exact
gain is their difference; eq. (3) is its second-order Taylor expansion in λt, accurate only
while λμ is small.

Skill durations: a gamma distribution with shape μ²/σ² and scale σ²/μ (so mean μ, std σ; a
point mass at μ when σ = 0). Its Laplace transform E[e^{−at}] = (1 + aσ²/μ)^{−μ²/σ²} gives the
exact success gain in closed form; eq. (2) and (3) depend on μ and σ only.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

_MC_CHUNK = 1_000_000


@dataclass(frozen=True)
class SkillModel:
    """Parameters of Appendix A: skill duration mean/std (s), misalignment rate (1/s), detection."""

    mu: float
    sigma: float
    lam: float
    p_d: float
    dt: float

    def __post_init__(self) -> None:
        if not self.mu > 0:
            raise ValueError(f"mu must be > 0, got {self.mu}")
        if self.sigma < 0:
            raise ValueError(f"sigma must be >= 0, got {self.sigma}")
        if self.lam < 0:
            raise ValueError(f"lam must be >= 0, got {self.lam}")
        if not 0 <= self.p_d <= 1:
            raise ValueError(f"p_d must be in [0, 1], got {self.p_d}")
        if self.dt < 0:
            raise ValueError(f"dt must be >= 0, got {self.dt}")

    @property
    def second_moment(self) -> float:
        """E[t²] = μ² + σ²."""
        return self.mu**2 + self.sigma**2

    @property
    def gamma_shape_scale(self) -> tuple[float, float] | None:
        """(k, θ) of the gamma skill-duration distribution; None for the point mass (σ = 0)."""
        if self.sigma == 0:
            return None
        return self.mu**2 / self.sigma**2, self.sigma**2 / self.mu


def closed_form_time_saving(m: SkillModel) -> float:
    """Theorem 1, eq. (2)/(12): E(t_s) = p_d λ (μ² + σ²) / 2 − p_d λ μ Δt."""
    return m.p_d * m.lam * m.second_moment / 2 - m.p_d * m.lam * m.mu * m.dt


def closed_form_success_gain(m: SkillModel) -> float:
    """Theorem 1, eq. (3)/(14): second-order E(P_s) ≈ p_d λ μ − (2 p_d − p_d²) λ² (μ² + σ²) / 2."""
    return m.p_d * m.lam * m.mu - (2 * m.p_d - m.p_d**2) * m.lam**2 * m.second_moment / 2


def laplace_transform(m: SkillModel, a: float) -> float:
    """E[e^{−a t}] for the skill-duration distribution."""
    shape_scale = m.gamma_shape_scale
    if shape_scale is None:
        return math.exp(-a * m.mu)
    k, theta = shape_scale
    return math.exp(-k * math.log1p(a * theta))


def exact_success_gain(m: SkillModel) -> float:
    """E[e^{−λ(1−p_d)t}] − E[e^{−λt}]: the quantity eq. (3) approximates (eq. 13-14 without Taylor)."""
    return laplace_transform(m, m.lam * (1 - m.p_d)) - laplace_transform(m, m.lam)


def exact_capped_time_saving(m: SkillModel) -> float:
    """p_d λ E[(t − Δt)₊²] / 2: the saving when a detected event costs min(Δt, t − s)."""
    return m.p_d * m.lam * _positive_part_second_moment(m) / 2


def _positive_part_second_moment(m: SkillModel) -> float:
    """E[(t − Δt)₊²] = E[(t − Δt)²] − E[(t − Δt)²; t < Δt]."""
    full = m.second_moment - 2 * m.dt * m.mu + m.dt**2
    shape_scale = m.gamma_shape_scale
    if shape_scale is None:
        return max(m.mu - m.dt, 0.0) ** 2
    k, theta = shape_scale
    x = m.dt / theta
    # E[t^j; t < Δt] = θ^j Γ(k + j) / Γ(k) · P(k + j, Δt / θ)
    partial = [
        theta**j * math.exp(math.lgamma(k + j) - math.lgamma(k)) * regularized_lower_gamma(k + j, x) for j in range(3)
    ]
    below = partial[2] - 2 * m.dt * partial[1] + m.dt**2 * partial[0]
    return full - below


def regularized_lower_gamma(s: float, x: float) -> float:
    """P(s, x) = γ(s, x) / Γ(s): series for x < s + 1, Lentz continued fraction otherwise."""
    if x <= 0:
        return 0.0
    log_prefactor = s * math.log(x) - x - math.lgamma(s)
    if x < s + 1:
        term = total = 1.0 / s
        n = s
        while abs(term) > abs(total) * 1e-16:
            n += 1
            term *= x / n
            total += term
        return total * math.exp(log_prefactor)
    tiny = 1e-300
    b = x + 1 - s
    c = 1 / tiny
    d = 1 / b
    h = d
    for i in range(1, 10_000):
        an = -i * (i - s)
        b += 2
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1 / d
        delta = d * c
        h *= delta
        if abs(delta - 1) < 1e-16:
            break
    return 1.0 - math.exp(log_prefactor) * h


@dataclass(frozen=True)
class MonteCarloResult:
    """Sample means of the Appendix-A model and their standard errors."""

    n: int
    time_saving_s: float
    time_saving_se: float
    capped_time_saving_s: float
    success_gain: float
    success_gain_se: float


class _Moments:
    def __init__(self) -> None:
        self.n = 0
        self.total = 0.0
        self.total_sq = 0.0

    def add(self, values: np.ndarray) -> None:
        self.n += values.size
        self.total += float(values.sum())
        self.total_sq += float(np.square(values).sum())

    @property
    def mean(self) -> float:
        return self.total / self.n

    @property
    def standard_error(self) -> float:
        variance = max(self.total_sq / self.n - self.mean**2, 0.0)
        return math.sqrt(variance / max(self.n - 1, 1))


def sample_durations(m: SkillModel, n: int, rng: np.random.Generator) -> np.ndarray:
    shape_scale = m.gamma_shape_scale
    if shape_scale is None:
        return np.full(n, m.mu)
    k, theta = shape_scale
    return rng.gamma(k, theta, size=n)


def monte_carlo(m: SkillModel, n: int = 1_000_000, seed: int = 0) -> MonteCarloResult:
    """Simulate n skills of the Appendix-A model, vectorised in chunks of a million."""
    if n < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    rng = np.random.default_rng(seed)
    saving, capped, gain = _Moments(), _Moments(), _Moments()
    for start in range(0, n, _MC_CHUNK):
        size = min(_MC_CHUNK, n - start)
        s, c, g = _simulate_chunk(m, size, rng)
        saving.add(s)
        capped.add(c)
        gain.add(g)
    return MonteCarloResult(
        n=n,
        time_saving_s=saving.mean,
        time_saving_se=saving.standard_error,
        capped_time_saving_s=capped.mean,
        success_gain=gain.mean,
        success_gain_se=gain.standard_error,
    )


def _simulate_chunk(m: SkillModel, size: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    t = sample_durations(m, size, rng)
    counts = rng.poisson(m.lam * t)  # eq. (1): M | t ~ Poisson(λ t)
    owner = np.repeat(np.arange(size), counts)
    remaining = rng.uniform(size=owner.size) * t[owner]  # t − s with s ~ U[0, t] (Lemma 1)
    detected = rng.uniform(size=owner.size) < m.p_d
    per_event_saving = np.where(detected, remaining - m.dt, 0.0)
    per_event_capped = np.where(detected, np.maximum(remaining - m.dt, 0.0), 0.0)
    saving = np.bincount(owner, weights=per_event_saving, minlength=size)
    capped = np.bincount(owner, weights=per_event_capped, minlength=size)
    undetected = counts - np.bincount(owner, weights=detected, minlength=size).astype(np.int64)
    gain = (undetected == 0).astype(np.float64) - (counts == 0).astype(np.float64)
    return saving, capped, gain


def compare(m: SkillModel, n: int = 1_000_000, seed: int = 0) -> dict:
    """Closed forms and Monte-Carlo side by side (the JSON of ``doremi theory``)."""
    mc = monte_carlo(m, n, seed)
    exact_gain = exact_success_gain(m)
    second_order = closed_form_success_gain(m)
    closed_saving = closed_form_time_saving(m)
    return {
        "params": asdict(m),
        "duration_distribution": "gamma(shape=mu^2/sigma^2, scale=sigma^2/mu); point mass at mu if sigma=0",
        "closed_form": {
            "time_saving_s": closed_saving,
            "success_gain": second_order,
            "exact_success_gain": exact_gain,
            "exact_capped_time_saving_s": exact_capped_time_saving(m),
        },
        "monte_carlo": asdict(mc),
        "errors": {
            "time_saving_mc_vs_eq2_rel": _relative(mc.time_saving_s, closed_saving),
            "success_gain_mc_vs_exact_rel": _relative(mc.success_gain, exact_gain),
            "success_gain_eq3_vs_exact_rel": _relative(second_order, exact_gain),
            "eq2_vs_capped_rel": _relative(closed_saving, exact_capped_time_saving(m)),
        },
    }


def _relative(value: float, reference: float) -> float | None:
    return None if reference == 0 else (value - reference) / abs(reference)
