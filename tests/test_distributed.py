"""Training on several processes: ``torchrun`` with 2 CPU ranks (gloo) over 127.0.0.1.

The test runs this very file under ``torchrun --nproc-per-node 2``; as a script it is the
worker: it wraps ``HierRunner._after_iteration`` so that each rank writes, after every update,
a digest of its actor and critic parameters into ``OUT/rank<R>.jsonl``, then runs the real
command line, ``hiercontrol train --config ... --run-dir ...``.
"""

import hashlib
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]

TINY = {
    "name": "tiny",
    "env": {"num_envs": 8, "nthread": 1},
    "runner": {"iterations": 2, "num_steps_per_env": 4, "save_interval": 1},
    # adaptive: the KL is all-reduced and rank 0's learning rate broadcast, on gloo too
    "ppo": {"num_mini_batches": 2, "num_learning_epochs": 1, "schedule": "adaptive"},
}


def digest(state_dict: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(state_dict):
        h.update(k.encode())
        h.update(state_dict[k].detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def _worker(out: Path, argv: list[str]) -> int:
    from hiercontrol.cli import main
    from hiercontrol.training.runner import HierRunner

    after = HierRunner._after_iteration

    def spy(self, it, loss, stats):
        after(self, it, loss, stats)
        row = {
            "it": it,
            "actor": digest(self.alg.actor.state_dict()),
            "critic": digest(self.alg.critic.state_dict()),
            "mean_reward": self.last_row["mean_reward"],
            "writes_metrics": self._csv is not None,
            "has_writer": self.logger.writer is not None,
            "world_size": torch.distributed.get_world_size(),
            "backend": torch.distributed.get_backend(),
        }
        with (out / f"rank{os.environ['RANK']}.jsonl").open("a") as f:
            f.write(json.dumps(row) + "\n")

    HierRunner._after_iteration = spy
    return main(argv)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_cpu_ranks_stay_in_sync_and_resume_in_one_process(tmp_path):
    from hiercontrol import checkpoint
    from hiercontrol.training.config import TrainConfig
    from hiercontrol.training.train import train

    cfg = TrainConfig.model_validate(TINY)
    cfg.to_yaml(tmp_path / "cfg.yaml")
    run, out = tmp_path / "run", tmp_path / "out"
    out.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("WORLD_SIZE", "RANK", "LOCAL_RANK")}
    env.update(GIT_PYTHON_REFRESH="quiet", GLOO_SOCKET_IFNAME="lo", OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2",
           "--master-addr", "127.0.0.1", "--master-port", str(_free_port()),
           __file__, str(out), "train", "--config", str(tmp_path / "cfg.yaml"),
           "--run-dir", str(run), "--no-progress"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=150)
    assert proc.returncode == 0, proc.stderr[-3000:]

    ranks = [
        [json.loads(line) for line in (out / f"rank{r}.jsonl").read_text().splitlines()]
        for r in (0, 1)
    ]
    assert [row["it"] for row in ranks[0]] == [row["it"] for row in ranks[1]] == [0, 1]
    for r0, r1 in zip(*ranks, strict=True):
        assert (r0["world_size"], r0["backend"]) == (2, "gloo")
        assert r0["actor"] == r1["actor"] and r0["critic"] == r1["critic"]  # bit for bit
        assert r0["mean_reward"] != r1["mean_reward"]  # own seed: own envs, own episodes
        assert r0["writes_metrics"] and r0["has_writer"]
        assert not r1["writes_metrics"] and not r1["has_writer"]
    assert ranks[0][0]["actor"] != ranks[0][1]["actor"]  # the updates changed the actor

    # rank 0's run dir: its checkpoint is the ranks' common actor; metrics count both ranks
    ckpt = checkpoint.load(run / "checkpoint.pt")
    assert ckpt["iter"] == 1 and ckpt["world_size"] == 2 and ckpt["curriculum"]["n_env"] == 8
    assert digest(ckpt["actor_state_dict"]) == ranks[1][-1]["actor"]
    rows = (run / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1].split(",")[1] == str(4 * 8 * 2)  # env_steps, both ranks
    assert "# world_size: 2" in (run / "config.yaml").read_text()
    assert TrainConfig.from_yaml(run / "config.yaml") == cfg

    # the checkpoint resumes in a single process with the same config
    row = train(cfg.model_copy(update={"runner": cfg.runner.model_copy(update={"iterations": 1})}),
                tmp_path / "single", resume=run / "checkpoint.pt", progress=False)  # fmt: skip
    assert row["iteration"] == 2
    after = checkpoint.load(tmp_path / "single" / "checkpoint.pt")
    assert after["iter"] == 2 and after["world_size"] == 1


if __name__ == "__main__":  # a torchrun worker (see the module docstring)
    sys.exit(_worker(Path(sys.argv[1]), sys.argv[2:]))
