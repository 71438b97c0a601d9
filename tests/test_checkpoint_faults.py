"""Checkpoints survive a full disk or a read-only run folder.

``save_atomic`` into a folder where the write fails part-way (ENOSPC), where the temporary file
cannot be created (EROFS, EACCES) or where the final rename fails: the previous checkpoint stays
intact and loadable, no temporary file is left behind and the error is one line naming the path
and the reason. A real 64 KiB tmpfs is used too where ``mount`` works (root), else skipped.
"""

from __future__ import annotations

import errno
import os
import subprocess
import tempfile
from pathlib import Path

import pytest
import torch

from hiercontrol import checkpoint


def _ckpt(n: int = 10) -> dict:
    return {"actor_state_dict": {"w": torch.arange(n, dtype=torch.float32)},
            "critic_state_dict": {}, "iter": n, "config": {"name": "x"}}  # fmt: skip


def _previous(folder: Path) -> Path:
    path = folder / "checkpoint.pt"
    checkpoint.save_atomic(_ckpt(3), path)
    return path


def _intact(folder: Path, path: Path) -> None:
    ckpt = checkpoint.load(path)
    assert ckpt["iter"] == 3 and torch.equal(ckpt["actor_state_dict"]["w"], torch.arange(3.0))
    assert sorted(p.name for p in folder.iterdir()) == ["checkpoint.pt"], "temporary file left"


def _one_line(err: BaseException, path: Path, reason: str) -> None:
    msg = str(err)
    assert "\n" not in msg and str(path) in msg and reason in msg, msg


class _FailingWrite:
    """A file object whose writes stop with ``code`` after ``limit`` bytes."""

    def __init__(self, f, limit: int, code: int):
        self.f, self.left, self.code = f, limit, code

    def write(self, data) -> int:
        data = memoryview(data).cast("B")
        if len(data) > self.left:
            self.f.write(data[: self.left])
            self.left = 0
            raise OSError(self.code, os.strerror(self.code))
        self.left -= len(data)
        return self.f.write(data)

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()


@pytest.mark.parametrize("limit", [0, 100, 5000])
def test_full_disk_part_way(tmp_path, monkeypatch, limit):
    path = _previous(tmp_path)
    real = os.fdopen
    monkeypatch.setattr(
        os, "fdopen", lambda fd, *a, **k: _FailingWrite(real(fd, *a, **k), limit, errno.ENOSPC)
    )
    with pytest.raises(OSError) as e:
        checkpoint.save_atomic(_ckpt(100_000), path)
    assert e.value.errno == errno.ENOSPC
    _one_line(e.value, path, "No space left on device")
    monkeypatch.undo()
    _intact(tmp_path, path)


def test_full_disk_on_fsync(tmp_path, monkeypatch):
    path = _previous(tmp_path)

    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OSError) as e:
        checkpoint.save_atomic(_ckpt(), path)
    _one_line(e.value, path, "No space left on device")
    monkeypatch.undo()
    _intact(tmp_path, path)


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES])
def test_read_only_folder(tmp_path, monkeypatch, code):
    path = _previous(tmp_path)

    def mkstemp(*a, **k):
        raise OSError(code, os.strerror(code), str(tmp_path / ".checkpoint.pt.x.tmp"))

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    with pytest.raises(OSError) as e:
        checkpoint.save_atomic(_ckpt(), path)
    assert e.value.errno == code
    _one_line(e.value, path, os.strerror(code))
    monkeypatch.undo()
    _intact(tmp_path, path)


def test_rename_fails(tmp_path, monkeypatch):
    """Read-only after the temporary file was written: it is removed, the old file stays."""
    path = _previous(tmp_path)

    def replace(src, dst):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError) as e:
        checkpoint.save_atomic(_ckpt(), path)
    _one_line(e.value, path, "Read-only file system")
    monkeypatch.undo()
    _intact(tmp_path, path)


def test_interrupt_mid_write_leaves_no_temp(tmp_path, monkeypatch):
    path = _previous(tmp_path)

    def fsync(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(KeyboardInterrupt):
        checkpoint.save_atomic(_ckpt(), path)
    monkeypatch.undo()
    _intact(tmp_path, path)


@pytest.fixture
def tiny_tmpfs(tmp_path):
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                           capture_output=True, timeout=10)  # fmt: skip
    except (OSError, subprocess.SubprocessError) as e:
        pytest.skip(f"mount not available: {e}")
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True, timeout=10)


def test_real_full_tmpfs(tiny_tmpfs):
    """A real ENOSPC (64 KiB tmpfs): torch's own zip writer would fail with "unexpected pos";
    save_atomic serialises in memory first, so the error is the OS's."""
    path = _previous(tiny_tmpfs)
    with pytest.raises(OSError) as e:
        checkpoint.save_atomic(_ckpt(100_000), path)  # 400 kB into 64 kB
    assert e.value.errno == errno.ENOSPC
    _one_line(e.value, path, "No space left on device")
    _intact(tiny_tmpfs, path)


def test_train_reports_a_failing_checkpoint_write_in_one_line(tmp_path, monkeypatch, capsys):
    """A full disk under the save inside a real (tiny) ``hiercontrol train``: exit 2, the error
    in one line, neither a checkpoint nor a temporary file in the run folder."""
    from hiercontrol import cli
    from hiercontrol.training.config import TrainConfig

    cfg = TrainConfig.model_validate({
        "name": "tiny", "env": {"num_envs": 4, "nthread": 1},
        "runner": {"iterations": 2, "num_steps_per_env": 2, "save_interval": 1,
                   "hidden_dims": [32], "torch_threads": 1},
        "ppo": {"num_mini_batches": 1, "num_learning_epochs": 1},
    })  # fmt: skip
    cfg.to_yaml(tmp_path / "cfg.yaml")
    run = tmp_path / "run"
    real = os.fdopen
    monkeypatch.setattr(
        os, "fdopen", lambda fd, *a, **k: _FailingWrite(real(fd, *a, **k), 100, errno.ENOSPC)
    )
    argv = ["train", "--config", str(tmp_path / "cfg.yaml"), "--run-dir", str(run),
            "--no-progress"]  # fmt: skip
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == (
        f"hiercontrol train: error: cannot write checkpoint {run / 'checkpoint.pt'}: "
        "No space left on device"
    )
    assert [r.split(",")[0] for r in (run / "metrics.csv").read_text().splitlines()[1:]] == ["0"]
    assert not (run / "checkpoint.pt").exists() and not list(run.glob(".checkpoint.pt.*"))
