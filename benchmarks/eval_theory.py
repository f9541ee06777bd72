"""Theorem 1 in the paper's regimes: closed forms (eq. 2, eq. 3), the exact success gain and a
Monte-Carlo of Appendix A side by side, with the Monte-Carlo's cost.

    .venv/bin/python benchmarks/eval_theory.py [--n 4000000] [--seed 0]
"""

import argparse
import time

from evaluation.theory import SkillModel, compare

# Tabletop (Table 1: skills 1.5-3.5 s, drop rates 0.1-0.3/s) and room (Table 2: skills 5-30 s,
# drop rates 0.02-0.04/s); p_d 0.9-1.0 and Δt = 0.2 s (4.3).
REGIMES = {
    "tabletop pick-place p=0.2": SkillModel(mu=1.5, sigma=0.3, lam=0.2, p_d=0.95, dt=0.2),
    "tabletop pick-place p=0.3": SkillModel(mu=1.5, sigma=0.3, lam=0.3, p_d=0.95, dt=0.2),
    "tabletop stack p=0.1": SkillModel(mu=2.5, sigma=0.5, lam=0.1, p_d=0.9, dt=0.2),
    "tabletop slow skill p=0.3": SkillModel(mu=3.5, sigma=0.8, lam=0.3, p_d=1.0, dt=0.2),
    "room short skill p=0.04": SkillModel(mu=5.0, sigma=1.5, lam=0.04, p_d=0.9, dt=0.2),
    "room move-box p=0.02": SkillModel(mu=10.0, sigma=2.5, lam=0.02, p_d=0.9, dt=0.2),
    "room move-box p=0.04": SkillModel(mu=15.0, sigma=4.0, lam=0.04, p_d=0.95, dt=0.2),
    "room long skill p=0.04": SkillModel(mu=30.0, sigma=5.0, lam=0.04, p_d=0.95, dt=0.2),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=4_000_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"Monte-Carlo: {args.n} skills per regime, seed {args.seed}; durations gamma(mean μ, std σ)")
    print(
        "| regime | μ | σ | λ | p_d | eq.(2) t_s | MC t_s | MC−eq.(2) | capped exact | exact gain | MC gain "
        "| MC−exact | eq.(3) gain | eq.(3)−exact | MC s |"
    )
    print("|" + "---|" * 15)
    for name, m in REGIMES.items():
        started = time.perf_counter()
        out = compare(m, n=args.n, seed=args.seed)
        elapsed = time.perf_counter() - started
        cf, mc, err = out["closed_form"], out["monte_carlo"], out["errors"]
        print(
            f"| {name} | {m.mu:g} | {m.sigma:g} | {m.lam:g} | {m.p_d:g} | {cf['time_saving_s']:.4f} "
            f"| {mc['time_saving_s']:.4f} | {err['time_saving_mc_vs_eq2_rel']:+.2%} "
            f"| {cf['exact_capped_time_saving_s']:.4f} | {cf['exact_success_gain']:.4f} | {mc['success_gain']:.4f} "
            f"| {err['success_gain_mc_vs_exact_rel']:+.2%} | {cf['success_gain']:.4f} "
            f"| {err['success_gain_eq3_vs_exact_rel']:+.1%} | {elapsed:.2f} |"
        )


if __name__ == "__main__":
    main()
