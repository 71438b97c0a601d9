"""``hiercontrol`` command line: run, reference, bench."""

from __future__ import annotations

import argparse
import json
import sys

from pydantic import ValidationError


def _emit(out: dict, as_json: bool) -> int:
    """One JSON object, or aligned ``key: value`` lines for people."""
    if as_json:
        print(json.dumps(out))
    else:
        width = max(map(len, out))
        for k, v in out.items():
            print(f"{k:>{width}}: {v}")
    return 0


def _add_run(sub) -> None:
    p = sub.add_parser("run", help="run the composed controller on one simulated robot")
    p.add_argument("--robot", default="a1")
    p.add_argument(
        "--policy",
        default="nominal",
        help="nominal (action 0) | baseline-gains (eq. 3 at kp 28, kd 0.7) | checkpoint",
    )
    p.add_argument("--law", default="fixed-pd", help="fixed-pd | variable-impedance | cubic-spring")
    p.add_argument("--kp", type=float, help="fixed-pd stiffness, Nm/rad (default 28)")
    p.add_argument("--kd", type=float, help="fixed-pd damping, Nms/rad (default 0.7)")
    p.add_argument("--reference", default="auto", help="auto (stand at 0 m/s) | trot | stand")
    p.add_argument("--course", default="flat", choices=["flat"])
    p.add_argument("--cmd-vel", type=float, default=0.0, help="forward command, m/s (0: stand)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--latency-ms", type=float, default=20.0)
    p.add_argument("--torque-limits", default="default", choices=["default", "paper", "urdf"])
    p.add_argument(
        "--no-gravity-ff",
        action="store_true",
        help="the paper's law exactly: no model feed-forward along the reference",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _run(args) -> int:
    from hiercontrol.controller import Rates
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.factory import make_law, make_policy, make_reference
    from hiercontrol.references import TrotConfig
    from hiercontrol.robots import load_robot
    from hiercontrol.sim.runner import run_episode

    robot = load_robot(args.robot, args.torque_limits)
    cfg = TrotConfig(gravity_feedforward=not args.no_gravity_ff)
    gains = {k: v for k, v in (("kp", args.kp), ("kd", args.kd)) if v is not None}
    if gains and args.law != "fixed-pd":
        raise ValueError(
            "--kp/--kd set the fixed-pd law's gains; eq. 3 laws take them from the policy"
        )
    law = make_law(args.law, robot.torque_limits, **gains)
    policy = make_policy(args.policy, law)
    cfg.check_command(args.cmd_vel)
    reference = make_reference(robot, args.reference, args.cmd_vel, cfg)
    rates = Rates(latency_s=args.latency_ms / 1000.0)
    res = run_episode(
        robot,
        GroundTruthEstimator(),
        reference,
        law,
        policy,
        args.cmd_vel,
        args.duration,
        seed=args.seed,
        rates=rates,
    )
    out = {
        "robot": args.robot,
        "law": args.law,
        "policy": args.policy,
        **gains,
        "course": args.course,
        "reference": type(reference).__name__,
        "cmd_vel": args.cmd_vel,
        "latency_ms": args.latency_ms,
        "seed": args.seed,
        **res.summary(),
    }
    return _emit(out, args.json)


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
    return _emit(rep, args.json)


def _add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks")
    bsub = p.add_subparsers(dest="bench", required=True)
    c = bsub.add_parser("control", help="the 1 kHz tick and one policy inference")
    c.add_argument("--ticks", type=int, default=10000)
    c.add_argument("--law", default="variable-impedance")
    c.add_argument("--json", action="store_true")
    e = bsub.add_parser("env", help="batched env throughput against raw and naive rollouts")
    e.add_argument("--num-envs", type=int, default=256)
    e.add_argument("--windows", type=int, default=10)
    e.add_argument("--json", action="store_true")


def _bench(args) -> int:
    if args.bench == "env":
        from hiercontrol.training.bench_env import bench_env

        return _emit(bench_env(num_envs=args.num_envs, windows=args.windows), args.json)
    from hiercontrol.bench import bench_control

    res = bench_control(ticks=args.ticks, law_name=args.law)
    return _emit(res, args.json)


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
    return _emit({"run_dir": run_dir, **row}, True)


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
    return _emit(out, args.json)


COMMANDS = {
    "run": (_add_run, _run),
    "reference": (_add_reference, _reference),
    "bench": (_add_bench, _bench),
    "train": (_add_train, _train),
    "curriculum": (_add_curriculum, _curriculum),
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hiercontrol`` console script; returns the exit code."""
    parser = argparse.ArgumentParser(prog="hiercontrol", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for add, _ in COMMANDS.values():
        add(sub)
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command][1](args)
    except (ValueError, ValidationError) as e:
        print(f"hiercontrol {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
