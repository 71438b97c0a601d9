"""``hiercontrol reference | bench | train | curriculum``."""

from __future__ import annotations

import sys

from hiercontrol.cli.common import emit


def _add_reference(sub) -> None:
    p = sub.add_parser("reference", help="properties of the trot reference (eq. 1)")
    p.add_argument("--robot", default="a1")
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
    c.add_argument("--ticks", type=int, default=10000)
    c.add_argument("--law", default="variable-impedance")
    c.add_argument("--estimator", default="ground-truth", help="ground-truth | ekf")
    c.add_argument("--json", action="store_true")
    e = bsub.add_parser("env", help="batched env throughput against raw and naive rollouts")
    e.add_argument("--num-envs", type=int, default=256)
    e.add_argument("--windows", type=int, default=10)
    e.add_argument("--json", action="store_true")


def _bench(args) -> int:
    if args.bench == "env":
        from hiercontrol.training.bench_env import bench_env

        return emit(bench_env(num_envs=args.num_envs, windows=args.windows), args.json)
    from hiercontrol.bench import bench_control

    res = bench_control(ticks=args.ticks, law_name=args.law, estimator=args.estimator)
    return emit(res, args.json)


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="PPO training (rsl-rl) in the batched MuJoCo env")
    p.add_argument("--config", default="configs/a1_vi_lat20.yaml", help="YAML preset")
    p.add_argument("--num-envs", type=int)
    p.add_argument("--iterations", type=int, help="iterations to run (more, when resuming)")
    p.add_argument("--run-dir", help="default: runs/<config name>")
    p.add_argument("--resume", metavar="CKPT", help="continue from a checkpoint.pt")
    p.add_argument("--seed", type=int)
    p.add_argument("--no-progress", action="store_true")


def _train(args) -> int:
    from hiercontrol.training.config import TrainConfig
    from hiercontrol.training.train import train

    cfg = TrainConfig.from_yaml(args.config)
    data = cfg.model_dump()
    if args.num_envs is not None:
        data["env"]["num_envs"] = args.num_envs
    if args.iterations is not None:
        data["runner"]["iterations"] = args.iterations
    if args.seed is not None:
        data["seed"] = args.seed
    cfg = TrainConfig.model_validate(data)
    run_dir = args.run_dir or f"runs/{cfg.name}"
    try:
        row = train(cfg, run_dir, resume=args.resume, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"interrupted: checkpoint saved in {run_dir}/checkpoint.pt", file=sys.stderr)
        return 130
    return emit({"run_dir": run_dir, **row}, True)


def _add_curriculum(sub) -> None:
    p = sub.add_parser("curriculum", help="the curriculum state of a checkpoint (Fig. 5)")
    p.add_argument("checkpoint", help="a training checkpoint.pt")
    p.add_argument("--plot", metavar="FILE.png", help="draw Fig. 5")
    p.add_argument("--json", action="store_true")


def _curriculum(args) -> int:
    import numpy as np

    from hiercontrol.training import checkpoint
    from hiercontrol.training.curriculum import Curriculum, CurriculumConfig

    ckpt = checkpoint.load(args.checkpoint)
    state = ckpt["curriculum"]
    cur = Curriculum(state["n_env"], CurriculumConfig(**ckpt["config"]["env"]["curriculum"]),
                     np.random.default_rng(0))  # fmt: skip
    cur.load_state_dict(state)
    out = {"iteration": ckpt["iter"], "n_env": state["n_env"], **cur.stats()}
    if args.plot:
        cur.plot(args.plot)
        out["plot"] = args.plot
    return emit(out, args.json)
