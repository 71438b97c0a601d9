"""``hiercontrol reference | bench | train | curriculum``."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from hiercontrol.cli.common import ESTIMATORS, LAWS, ROBOTS, choice, emit

#: fewest ticks ``bench control`` takes (hiercontrol.bench.bench_control's own check)
MIN_TICKS = 10000


def _add_reference(sub) -> None:
    p = sub.add_parser("reference", help="properties of the trot reference (eq. 1)")
    p.add_argument("--robot", default="a1", type=choice("robot", ROBOTS), choices=ROBOTS)
    p.add_argument("--cmd-vel", type=float, default=2.0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", metavar="FILE.png", help="draw the Fig. 2 foot trajectory")


def _reference(args) -> int:
    from hiercontrol.references import TrotConfig, plot_foot_trajectory, reference_report
    from hiercontrol.robots import load_robot

    robot = load_robot(args.robot)
    cfg = TrotConfig()
    rep = reference_report(robot, cfg, args.cmd_vel)
    if args.plot:
        plot_foot_trajectory(robot, cfg, args.cmd_vel, args.plot)
        rep["plot"] = args.plot
    return emit(rep, args.json)


def _add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks")
    bsub = p.add_subparsers(dest="bench", required=True)
    c = bsub.add_parser("control", help="the 1 kHz tick and one policy inference")
    c.add_argument("--ticks", type=int, default=10000, help=f">= {MIN_TICKS}")
    c.add_argument("--law", default="variable-impedance", type=choice("law", LAWS), choices=LAWS)
    c.add_argument(
        "--estimator",
        default="ground-truth",
        type=choice("estimator", ESTIMATORS),
        choices=ESTIMATORS,
    )
    c.add_argument("--json", action="store_true")
    e = bsub.add_parser("env", help="batched env throughput against raw and naive rollouts")
    e.add_argument("--num-envs", type=int, default=256)
    e.add_argument("--windows", type=int, default=10)
    e.add_argument("--terrain", choices=("flat", "mixed"), default="flat")
    e.add_argument("--height", type=float, default=0.05, help="m, for --terrain mixed")
    e.add_argument(
        "--backend",
        choices=("mujoco", "warp"),
        default="mujoco",
        help="warp: MuJoCo Warp against the C backend on this machine (physics and env steps/s)",
    )
    e.add_argument("--device", default="cpu", help="Warp device for --backend warp: cpu, cuda[:k]")
    e.add_argument(
        "--collision",
        choices=("heightfield", "boxes"),
        default=None,
        help="how piecewise-flat maps collide (default: the training config's terrain.collision)",
    )
    e.add_argument("--json", action="store_true")


def _bench(args) -> int:
    if args.bench == "env" and args.backend == "warp":
        from hiercontrol.training.bench_warp import bench_warp

        res = bench_warp(
            args.num_envs,
            args.windows,
            args.device,
            terrain=args.terrain,
            height=args.height,
            collision=args.collision,
        )
        return emit(res, args.json)
    if args.bench == "env":
        if args.device != "cpu":
            raise ValueError("--device needs --backend warp (the C backend runs on CPU)")
        from hiercontrol.training.bench_env import bench_env

        res = bench_env(
            args.num_envs,
            args.windows,
            terrain=args.terrain,
            height=args.height,
            collision=args.collision,
        )
        return emit(res, args.json)
    if args.ticks < MIN_TICKS:  # before the 3 s of imports
        raise ValueError(f"--ticks must be >= {MIN_TICKS} for a stable p99, got {args.ticks}")
    from hiercontrol.bench import bench_control

    res = bench_control(ticks=args.ticks, law_name=args.law, estimator=args.estimator)
    return emit(res, args.json)


def _add_train(sub) -> None:
    p = sub.add_parser(
        "train",
        help="PPO training (rsl-rl) in the batched MuJoCo env",
        description="Train with PPO. KEY=VALUE overrides set any config key, dotted "
        "(ppo.learning_rate=3e-4 env.reward.lin.weight=2 env.num_envs=64), validated like "
        "the YAML.",
    )
    p.add_argument(
        "--config",
        help="a YAML file or a packaged preset name (a1_vi_lat20, a1_vi_lat0, a1_pd_lat20, "
        "a1_pd_lat0); default: the a1_vi_lat20 preset",
    )
    p.add_argument("--num-envs", type=int, help="= env.num_envs=N")
    p.add_argument("--iterations", type=int, help="iterations to run (more, when resuming)")
    p.add_argument(
        "--run-dir",
        help="default: runs/<config name>/<YYYYmmdd-HHMMSS>; a folder that already holds a "
        "run needs --resume or --force",
    )
    p.add_argument("--resume", metavar="CKPT", help="continue from a checkpoint.pt")
    p.add_argument("--force", action="store_true", help="write into a --run-dir holding a run")
    p.add_argument("--seed", type=int, help="= seed=S")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--dry-run", action="store_true", help="print the resolved config and exit")
    p.add_argument(
        "overrides", nargs="*", metavar="KEY=VALUE", help="config overrides, e.g. ppo.gamma=0.98"
    )


def _train(args) -> int:
    from hiercontrol.assets import resolve_config
    from hiercontrol.cli.common import check_run_dir, new_run_dir

    config = resolve_config(args.config)
    if args.resume is not None and not Path(args.resume).is_file():
        raise ValueError(f"--resume {args.resume!r}: no such checkpoint file")
    if args.run_dir is not None:
        check_run_dir(args.run_dir, resume=args.resume is not None, force=args.force)
    from hiercontrol.overrides import override_model
    from hiercontrol.training.config import TrainConfig

    cfg = TrainConfig.from_yaml(config)
    given = (("env.num_envs", args.num_envs), ("runner.iterations", args.iterations),
             ("seed", args.seed))  # fmt: skip
    flags = [f"{k}={v}" for k, v in given if v is not None]
    cfg = override_model(cfg, [*args.overrides, *flags])  # the flags win
    if args.run_dir is not None:
        run_dir = Path(args.run_dir)
    else:
        run_dir = new_run_dir("runs", cfg.name, create=not args.dry_run)
    if args.dry_run:
        import yaml

        print(f"# config: {config}\n# run dir: {run_dir}")
        print(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False), end="")
        return 0
    from hiercontrol.training.train import train

    print(f"run dir: {run_dir}", file=sys.stderr)
    try:  # rsl-rl prints to stdout ("Storing git diff..."): keep stdout for the JSON result
        with contextlib.redirect_stdout(sys.stderr):
            row = train(cfg, run_dir, resume=args.resume, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"interrupted: checkpoint saved in {run_dir}/checkpoint.pt", file=sys.stderr)
        return 130
    return emit({"run_dir": str(run_dir), **row}, True)


def _add_plot_training(sub) -> None:
    p = sub.add_parser("plot-training", help="learning curves of a run's metrics.csv")
    p.add_argument("source", metavar="RUN_DIR_or_metrics.csv")
    p.add_argument("--out", metavar="FILE.png", help="default: learning_curves.png beside it")
    p.add_argument("--x", choices=("iteration", "sim_days", "wall_hours"), default="iteration")
    p.add_argument("--compare", metavar="RUN_DIR_or_metrics.csv", help="another run, dashed")
    p.add_argument("--json", action="store_true")


def _plot_training(args) -> int:
    from hiercontrol.cli.common import note_overwrite
    from hiercontrol.training.plot import metrics_path, plot_training

    csv = metrics_path(args.source)
    out = Path(args.out) if args.out else csv.parent / "learning_curves.png"
    if out.suffix != ".png":
        raise ValueError(f"--out must end in .png, got {str(out)!r}")
    note_overwrite(out)
    return emit(plot_training(csv, out, x=args.x, compare=args.compare), args.json)


def _add_curriculum(sub) -> None:
    p = sub.add_parser("curriculum", help="the curriculum state of a checkpoint (Fig. 5)")
    p.add_argument("checkpoint", help="a training checkpoint.pt")
    p.add_argument("--plot", metavar="FILE.png", help="draw Fig. 5")
    p.add_argument("--json", action="store_true")


def _curriculum(args) -> int:
    if not Path(args.checkpoint).is_file():
        raise ValueError(f"checkpoint {args.checkpoint!r}: no such file")
    import numpy as np

    from hiercontrol import checkpoint
    from hiercontrol.training.curriculum import Curriculum, CurriculumConfig

    ckpt = checkpoint.load(args.checkpoint)
    if "curriculum" not in ckpt:
        raise ValueError(
            f"{args.checkpoint}: not a hiercontrol training checkpoint (no curriculum)"
        )
    state = ckpt["curriculum"]
    cur = Curriculum(state["n_env"], CurriculumConfig(**ckpt["config"]["env"]["curriculum"]),
                     np.random.default_rng(0))  # fmt: skip
    cur.load_state_dict(state)
    out = {"iteration": ckpt["iter"], "n_env": state["n_env"], **cur.stats()}
    if args.plot:
        cur.plot(args.plot)
        out["plot"] = args.plot
    return emit(out, args.json)
