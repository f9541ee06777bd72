"""``doremi theory`` (Theorem 1) and ``doremi eval`` (the paper's sweeps)."""

import argparse
import json
import math
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    _register_theory(subparsers)
    _register_eval(subparsers)
    _register_video(subparsers)


def _register_video(subparsers: argparse._SubParsersAction) -> None:
    from orchestrator.cli import add_backend_arguments, add_task_arguments

    p = subparsers.add_parser(
        "video",
        help="run one episode in-process and write its film (frames bordered green/red by verdict)",
        description="Runs one episode on the in-process services in the fast clock and writes an MP4 or GIF of "
        "the camera view at real speed (one frame every 1/fps s of sim time), each frame from the first detector "
        "tick on bordered by the verdict of the latest tick: green (every constraint satisfied) or red (a 'no'), "
        "captioned with the running skill and its constraints (paper Figures 11-12). The episode flags are those "
        "of `doremi run`.",
    )
    add_task_arguments(p)
    add_backend_arguments(p.add_argument_group("services (in-process)"))
    p.add_argument("--fps", type=float, default=5.0, help="frames per second of sim time (5: one per Δt = 0.2 s)")
    p.add_argument("--out", required=True, metavar="PATH", help="episode.mp4 or episode.gif")
    p.set_defaults(func=video_command)


def video_command(args: argparse.Namespace) -> int:
    from evaluation.record import record_episode
    from orchestrator.cli import build_task

    task = build_task(args, clock="fast", command="doremi video")
    try:
        result, path = record_episode(
            task, args.out, planner_backend=args.planner_backend, detector_backend=args.detector_backend, fps=args.fps
        )
    except ValueError as exc:
        print(f"doremi video: {exc}", file=sys.stderr)
        return 2
    print(
        f"{path}: success={result.success} exec_time={result.exec_time_s:.1f}s violations={len(result.violations)} "
        f"({result.ended_reason})"
    )
    return 0


def _register_theory(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "theory",
        help="Theorem 1: closed forms (eq. 2, 3) beside a Monte-Carlo of Appendix A",
        description="Expected time saving and success-rate gain of immediate detection and re-planning "
        "(Theorem 1), closed forms beside a Monte-Carlo simulation; or, with --measured, the saving that "
        "eq. (2) predicts from an eval run's measured parameters (as stated, and with its corrections: drops "
        "only while holding, DoReMi's settle wait, the steps after an abort, the pairs without a drop; also "
        "at the drops that happened) beside the paired saving measured in it.",
    )
    p.add_argument(
        "--mu", type=float, help="mean skill duration μ (s); μ, σ, λ, p_d, Δt are required without --measured"
    )
    p.add_argument("--sigma", type=float, help="std of the skill duration σ (s)")
    p.add_argument("--lam", type=float, help="misalignment rate λ (1/s)")
    p.add_argument("--pd", type=float, help="probability p_d that a misalignment is detected")
    p.add_argument("--dt", type=float, help="detector reaction time Δt (s)")
    p.add_argument("--monte-carlo", type=int, default=1_000_000, metavar="N", help="simulated skills")
    p.add_argument("--seed", type=int, default=0, metavar="K", help="seed of the Monte-Carlo simulation")
    p.add_argument(
        "--measured",
        metavar="RESULTS",
        help="results.json (or its folder) of a doremi eval run; --mu … --dt then override its measured values",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=theory_command)


def theory_command(args: argparse.Namespace) -> int:
    from evaluation.theory import SkillModel, compare

    if args.measured:
        return _measured(args)
    missing = [f"--{name}" for name in ("mu", "sigma", "lam", "pd", "dt") if getattr(args, name) is None]
    if missing:
        print(f"doremi theory: missing {', '.join(missing)} (or give --measured RESULTS)", file=sys.stderr)
        return 2
    try:
        model = SkillModel(mu=args.mu, sigma=args.sigma, lam=args.lam, p_d=args.pd, dt=args.dt)
        out = compare(model, n=args.monte_carlo, seed=args.seed)
    except ValueError as exc:
        print(f"doremi theory: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    cf, mc, err = out["closed_form"], out["monte_carlo"], out["errors"]
    print(
        f"Theorem 1 for μ={args.mu} s, σ={args.sigma} s, λ={args.lam}/s, p_d={args.pd}, Δt={args.dt} s "
        f"(Monte-Carlo: {args.monte_carlo} skills, seed {args.seed})"
    )
    print(
        f"  time saving   eq. (2) {cf['time_saving_s']:.5f} s   Monte-Carlo {mc['time_saving_s']:.5f} s "
        f"(±{mc['time_saving_se']:.5f})   rel. diff {err['time_saving_mc_vs_eq2_rel']:+.2%}"
    )
    print(
        f"  capped cost   exact   {cf['exact_capped_time_saving_s']:.5f} s   "
        f"Monte-Carlo {mc['capped_time_saving_s']:.5f} s"
    )
    print(
        f"  success gain  exact   {cf['exact_success_gain']:.5f}     Monte-Carlo {mc['success_gain']:.5f} "
        f"(±{mc['success_gain_se']:.5f})   rel. diff {err['success_gain_mc_vs_exact_rel']:+.2%}"
    )
    print(
        f"                eq. (3) {cf['success_gain']:.5f}     error of the second-order formula "
        f"{err['success_gain_eq3_vs_exact_rel']:+.2%}"
    )
    return 0


def _measured(args: argparse.Namespace) -> int:
    from evaluation.measured import compare_measured
    from evaluation.report import load_results

    try:
        document = load_results(args.measured)
    except (OSError, ValueError) as exc:
        print(f"doremi theory: cannot read {args.measured}: {exc}", file=sys.stderr)
        return 2
    overrides = {"mu": args.mu, "sigma": args.sigma, "lam": args.lam, "p_d": args.pd, "dt": args.dt}
    rows = compare_measured(document, overrides=overrides)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    if not rows:
        print("no level with a drop rate and both DoReMi and IM episodes in this run", file=sys.stderr)
        return 1
    for row in rows:
        p = row["params"]
        ci, rci = row["measured_ci95_s"], row["conditional_residual_ci95_s"]
        print(
            f"{row['setting']} {row['level']}: μ={p['mu']:.2f} σ={p['sigma']:.2f} λ={p['lam']:g} p_d={p['p_d']:.2f} "
            f"Δt={p['dt']:g}\n  eq. (2) {row['predicted_saving_s']:+.2f} s/episode; corrected (held exposure, "
            f"reaction {row['reaction_time_s']:.2f} s) {_signed(row['corrected_saving_s'])}; settle wait "
            f"({row['settle_wait_s']:.2f} s per drop caught) {_signed(row['settle_wait_term_s'])}; recovery term "
            f"(measured) {_signed(row['recovery_term_s'])}; pairs without a drop (measured) "
            f"{_signed(row['other_misalignments_term_s'])}; total {_signed(row['corrected_total_s'])}\n"
            f"  at the drops that happened {_signed(row['conditional_saving_s'])}; total "
            f"{_signed(row['conditional_total_s'])}\n"
            f"  measured {_signed(row['measured_saving_s'])} s, 95 % CI "
            f"{'-' if ci is None else f'[{ci[0]:+.2f}, {ci[1]:+.2f}]'} ({row['paired_episodes']} pairs both solved); "
            f"gap to total {_percent(row['gap_to_corrected'])}, to the drops that happened "
            f"{_percent(row['gap_to_conditional'])} (residual {_signed(row['conditional_residual_s'], 3)} s, 95 % CI "
            f"{'-' if rci is None else f'[{rci[0]:+.3f}, {rci[1]:+.3f}]'})"
        )
    return 0


def _signed(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:+.{digits}f}"


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{value:+.0%}"


def _register_eval(subparsers: argparse._SubParsersAction) -> None:
    from evaluation.suites import ALL_SUITES, episodes_per_draw

    sizes = []
    for name in ALL_SUITES:
        levels, policies = episodes_per_draw(name)
        sizes.append(f"{name} {levels} × {policies} = {levels * policies}")
    table1 = math.prod(episodes_per_draw("table1"))
    p = subparsers.add_parser(
        "eval",
        help="run one of the paper's experiment sweeps in the fast clock",
        description="Runs a sweep in the fast clock with parallel workers and writes results.json, table.md "
        "(the paper's layout) and plots/*.png. A sweep runs levels × policies × S seeds × E episodes; "
        "levels × policies per suite: " + "; ".join(sizes) + f". For example --suite table1 --seeds 1 "
        f"--episodes 2 runs {table1} × 1 × 2 = {table1 * 2} episodes (the paper's table1: 4 seeds × 12 episodes).",
    )
    p.add_argument(
        "--suite",
        required=True,
        choices=[*ALL_SUITES, "all"],
        help="a paper table, unseen (the learned detector on unseen colours), or all of them",
    )
    p.add_argument("--seeds", type=int, default=1, metavar="S", help="seeds per cell (the ± spreads over seeds)")
    p.add_argument("--episodes", type=int, default=1, metavar="E", help="episodes per seed")
    p.add_argument("--out", required=True, metavar="DIR", help="folder of results.json, table.md and plots/")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="local worker processes")
    p.add_argument("--ray-address", metavar="ADDR", help="run on an existing Ray cluster instead (needs ray)")
    p.add_argument("--base-seed", type=int, default=0, help="offsets every episode's seed")
    p.add_argument("--max-levels", type=int, metavar="L", help="only the first L (smallest) levels of each setting")
    p.add_argument(
        "--columns",
        metavar="NAMES",
        help="only these columns of the suite, comma-separated as the table names them (e.g. 'DoReMi,IM'); "
        "each column's episodes are the same as in a full run",
    )
    p.add_argument(
        "--runner",
        default=None,
        metavar="MODULE:CALLABLE",
        help="episode runner factory (default: the in-process stack)",
    )
    p.add_argument(
        "--planner-backend", default=None, help="planner backend of the in-process stack (default: PLANNER_BACKEND)"
    )
    p.add_argument(
        "--detector-backend",
        default=None,
        help="detector backend of the in-process stack ('none': load none; default: DETECTOR_BACKEND)",
    )
    p.add_argument(
        "--detector-mode",
        choices=["service", "oracle"],
        default=None,
        help="override every column's detector: 'oracle' answers from the sim's ground truth (default: each "
        "column's own, the service unless it says oracle)",
    )
    p.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite table.md and plots of the run in --out from its results.json",
    )
    p.set_defaults(func=eval_command)


def eval_command(args: argparse.Namespace) -> int:
    from pathlib import Path

    from evaluation.sweep import SweepOptions, run_suites

    if args.report_only:
        from evaluation.report import TABLE_FILE, regenerate
        from evaluation.suites import get_suite

        try:
            regenerate(get_suite(args.suite), Path(args.out))
        except (OSError, ValueError) as exc:
            print(f"doremi eval: {exc}", file=sys.stderr)
            return 2
        print((Path(args.out) / TABLE_FILE).read_text())
        return 0

    options = SweepOptions(
        seeds=args.seeds,
        episodes=args.episodes,
        workers=args.workers,
        ray_address=args.ray_address,
        base_seed=args.base_seed,
        max_levels=args.max_levels,
        columns=tuple(c.strip() for c in args.columns.split(",") if c.strip()) if args.columns is not None else None,
        runner=args.runner,
        planner_backend=args.planner_backend,
        detector_backend=args.detector_backend,
        detector_mode=args.detector_mode,
        command="doremi " + " ".join(sys.argv[1:]) if sys.argv[0].endswith("doremi") else " ".join(sys.argv),
    )
    try:
        return run_suites(args.suite, args.out, options)
    except ValueError as exc:
        print(f"doremi eval: {exc}", file=sys.stderr)
        return 2
