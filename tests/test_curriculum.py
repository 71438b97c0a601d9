"""Curriculum: eq. 5 scores, eq. 6 updates, Algorithm 1 maxima, state and plot."""

import json
import math

import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.training.curriculum import (
    Curriculum,
    CurriculumConfig,
    assign_max_difficulty,
    episode_score,
    n_limited,
)


def algorithm1_literal(n_env, v_max, h_max, sigma):
    """Algorithm 1 line by line, with 1-based arrays (index 0 unused)."""
    v = [None] + [v_max] * n_env
    h = [None] + [h_max] * n_env
    n_limit = math.floor((1 - math.sqrt(1 - sigma)) * n_env + 1e-9)
    for j in range(1, n_limit + 1):
        v[n_env - j + 1] = v_max * j / n_limit
    n_col = math.floor(math.sqrt(n_env))
    n_row, ncol = 0, 1
    for j in range(1, n_limit + 1):
        k = n_row * n_col + ncol
        h[k] = h_max * j / n_limit
        n_row += 1
        if n_row * n_col + ncol > n_env:
            n_row, ncol = 0, ncol + 1
    return np.array(v[1:]), np.array(h[1:])


@pytest.mark.parametrize("n", [1, 2, 4, 9, 10, 16, 17, 100, 1023, 1024])
@pytest.mark.parametrize("sigma", [0.0, 0.19, 0.36, 0.64, 0.96, 1.0])
def test_algorithm1_matches_literal(n, sigma):
    v, h = assign_max_difficulty(n, 3.0, 0.1, sigma)
    v_ref, h_ref = algorithm1_literal(n, 3.0, 0.1, sigma)
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-15)


def test_algorithm1_hand_checked():
    # N=10: N_limit = floor(0.4 * 10) = 4; N_col = 3, walk k = 1, 4, 7, 10 (1-based)
    v, h = assign_max_difficulty(10, 3.0, 0.1, 0.64)
    np.testing.assert_allclose(v, [3, 3, 3, 3, 3, 3, 3.0, 2.25, 1.5, 0.75])
    np.testing.assert_allclose(h, [0.025, 0.1, 0.1, 0.05, 0.1, 0.1, 0.075, 0.1, 0.1, 0.1])
    # N=4: N_limit = 1, so the only "limited" env gets the global maximum itself
    v, h = assign_max_difficulty(4, 3.0, 0.1, 0.64)
    np.testing.assert_allclose(v, 3.0)
    np.testing.assert_allclose(h, 0.1)
    # N=9: N_limit = 3; N_col = 3, k = 1, 4, 7
    v, h = assign_max_difficulty(9, 3.0, 0.1, 0.64)
    np.testing.assert_allclose(v, [3, 3, 3, 3, 3, 3, 3, 2, 1])
    np.testing.assert_allclose(h, np.array([1, 3, 3, 2, 3, 3, 3, 3, 3]) * 0.1 / 3)
    # N=16: N_limit = 6; N_col = 4: k = 1, 5, 9, 13, then 17 > 16 so the next column: 2, 6
    v, h = assign_max_difficulty(16, 3.0, 0.1, 0.64)
    np.testing.assert_allclose(v[10:], [3.0, 2.5, 2.0, 1.5, 1.0, 0.5])
    np.testing.assert_allclose(v[:10], 3.0)
    want = np.full(16, 0.1)
    want[[0, 4, 8, 12, 1, 5]] = 0.1 * np.arange(1, 7) / 6
    np.testing.assert_allclose(h, want)
    # sigma = 1: every env is walked once, column by column (uneven columns for N=10)
    _, h = assign_max_difficulty(10, 3.0, 1.0, 1.0)
    order = np.array([1, 4, 7, 10, 2, 5, 8, 3, 6, 9]) - 1
    np.testing.assert_allclose(h[order], np.arange(1, 11) / 10)


def test_algorithm1_n100_and_float_slack():
    v, h = assign_max_difficulty(100, 3.0, 0.1, 0.64)
    assert n_limited(100, 0.64) == 40
    np.testing.assert_allclose(v[60:], 3.0 * np.arange(40, 0, -1) / 40)
    walked = np.concatenate([np.arange(c, 100, 10) for c in range(4)])
    np.testing.assert_allclose(h[walked], 0.1 * np.arange(1, 41) / 40)
    assert np.sum(h < 0.1) == 39 and np.sum(v < 3.0) == 39
    # 1 - sqrt(1 - 0.19) is 0.0999...98 in floats; the exact value 0.1 * 10 is 1 env
    assert n_limited(10, 0.19) == 1


@pytest.mark.parametrize("n", [1024, 4096])
@pytest.mark.parametrize("sigma", [0.3, 0.64, 0.8])
def test_limited_share_is_sigma(n, sigma):
    v, h = assign_max_difficulty(n, 3.0, 0.1, sigma)
    share = np.mean((v < 3.0) | (h < 0.1))
    assert abs(share - sigma) < 0.015, share


def test_score_boundaries():
    cfg = CurriculumConfig()
    m = 1000
    cases = [  # (ep_len, v_mean, v_cmd, p)
        (1000, 1.0, 1.0, 1),
        (901, 0.81, 1.0, 1),
        (900, 1.0, 1.0, 0),  # length exactly 0.9 max is not > 0.9 max
        (1000, 0.8, 1.0, 0),  # v-bar exactly v_cmd - 0.2
        (500, 1.0, 1.0, 0),  # length exactly 0.5 max is not < 0.5 max
        (499, 1.0, 1.0, -1),
        (1000, 0.5, 1.0, 0),  # v-bar exactly v_cmd - 0.5
        (1000, 0.49, 1.0, -1),
        (700, 1.0, 1.0, 0),
        (1000, 0.6, 1.0, 0),
        (100, 0.0, 1.0, -1),
    ]
    ep, vm, vc, want = map(np.array, zip(*cases, strict=True))
    np.testing.assert_array_equal(episode_score(ep, m, vm, vc, cfg), want)
    # the thresholds come from the config
    loose = CurriculumConfig(len_success=0.8, v_margin_success=0.3)
    assert episode_score(np.array([850]), m, np.array([0.75]), np.array([1.0]), loose)[0] == 1


def test_update_moves_by_step_plus_noise():
    cfg = CurriculumConfig(sigma=0.0)  # no caps below the global maxima
    cur = Curriculum(200, cfg, rng=1)
    ids = np.arange(200)
    cur.update(ids, np.full(200, 1000), 1000, np.full(200, 0.5), rng=None)
    dv = cur.v_cmd - 0.5
    assert np.all((dv >= 0.2) & (dv <= 0.4)) and np.ptp(dv) > 0.15
    assert np.all((cur.h >= 0.005) & (cur.h <= 0.015)) and np.ptp(cur.h) > 0.0075
    before, h_before = cur.v_cmd.copy(), cur.h.copy()
    p = cur.update(ids, np.full(200, 100), 1000, cur.v_cmd, rng=None)  # too short: p = -1
    np.testing.assert_array_equal(p, -1)
    assert np.all(cur.v_cmd - before <= -0.2) and np.all(cur.v_cmd - before >= -0.4)
    dh = cur.h - h_before
    assert np.all((cur.h == 0.0) | ((dh <= -0.005) & (dh >= -0.015)))
    assert 0 < np.sum(cur.h == 0.0) < 200  # some went below 0 and were clipped


def test_survival_h_score_ignores_velocity():
    ids = np.arange(4)
    # full length but far behind the command: eq. 5 says -1, survival says +1 for h only
    lens, v_mean = np.array([1000, 1000, 700, 100]), np.array([0.0, 2.0, 0.0, 2.0])
    cur = {k: Curriculum(4, CurriculumConfig(sigma=0.0, v_init=1.0, h_init=0.05, v_noise=0.0,
                                             h_noise=0.0, h_score=k), rng=0)
           for k in ("paper", "survival")}  # fmt: skip
    p = {k: c.update(ids, lens, 1000, v_mean) for k, c in cur.items()}
    np.testing.assert_array_equal(p["paper"], [-1, 1, -1, -1])
    np.testing.assert_array_equal(p["survival"], p["paper"])  # the returned score stays eq. 5's
    np.testing.assert_allclose(cur["paper"].h, [0.04, 0.06, 0.04, 0.04])
    np.testing.assert_allclose(cur["survival"].h, [0.06, 0.06, 0.05, 0.04])
    np.testing.assert_allclose(cur["survival"].v_cmd, cur["paper"].v_cmd)
    with pytest.raises(ValidationError, match="h_score"):
        CurriculumConfig(h_score="length")


def test_update_clips_at_caps_and_zero():
    cur = Curriculum(100, CurriculumConfig(), rng=0)
    ids = np.arange(100)
    for _ in range(20):  # always successful: climbs to each env's own caps
        cur.update(ids, np.full(100, 1000), 1000, cur.v_cmd + 1.0)
    np.testing.assert_array_equal(cur.v_cmd, cur.v_max_j)
    np.testing.assert_array_equal(cur.h, cur.h_max_j)
    assert cur.reached.all() and cur.stats()["reached_share"] == 1.0
    for _ in range(20):
        cur.update(ids, np.full(100, 10), 1000, np.zeros(100))
    np.testing.assert_array_equal(cur.v_cmd, 0.0)
    np.testing.assert_array_equal(cur.h, 0.0)
    assert cur.reached.all()  # sticky: they have been at their caps


def test_only_ended_envs_change_and_masks():
    cur = Curriculum(16, rng=0)
    v0, h0 = cur.v_cmd.copy(), cur.h.copy()
    ids = np.array([2, 7, 11])
    cur.update(ids, np.full(3, 1000), 1000, np.full(3, 5.0))
    changed = np.flatnonzero(cur.v_cmd != v0)
    np.testing.assert_array_equal(changed, [2, 7, 11])
    np.testing.assert_array_equal(np.flatnonzero(cur.h != h0), [2, 7, 11])
    mask = np.zeros(16, dtype=bool)
    mask[[0, 5]] = True
    v1 = cur.v_cmd.copy()
    cur.update(mask, 1000, 1000, 5.0)
    np.testing.assert_array_equal(np.flatnonzero(cur.v_cmd != v1), [0, 5])
    cur.update(np.array([], dtype=int), np.array([]), 1000, np.array([]))  # nothing ended
    with pytest.raises(ValueError, match="repeat"):
        cur.update(np.array([1, 1]), np.full(2, 1000), 1000, np.ones(2))
    with pytest.raises(ValueError, match="env_ids"):
        cur.update(np.array([16]), np.full(1, 1000), 1000, np.ones(1))


def test_initial_values_are_clipped_to_caps():
    cur = Curriculum(10, rng=0)  # env 9 (0-based) has v_max_j = 0.75 > v_init; none below 0.5
    np.testing.assert_allclose(cur.v_cmd, 0.5)
    cur = Curriculum(100, CurriculumConfig(v_init=2.0, h_init=0.05), rng=0)
    np.testing.assert_allclose(cur.v_cmd, np.minimum(2.0, cur.v_max_j))
    np.testing.assert_allclose(cur.h, np.minimum(0.05, cur.h_max_j))
    assert cur.v_cmd[99] == pytest.approx(3.0 / 40)
    assert cur.reached_v[99] and not cur.reached_v[0]


def test_noise_is_seeded():
    def run(seed):
        cur = Curriculum(64, rng=seed)
        rng = np.random.default_rng(seed + 100)
        for _ in range(5):
            ids = np.flatnonzero(rng.random(64) < 0.5)
            cur.update(ids, np.full(ids.size, 1000), 1000, cur.v_cmd[ids])
        return cur.v_cmd, cur.h

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    # an explicit rng given to update is used instead of the stored one
    x, y = Curriculum(8, rng=0), Curriculum(8, rng=99)
    for cur in (x, y):
        cur.update(np.arange(8), 1000, 1000, 0.5, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(x.v_cmd, y.v_cmd)


def test_disabled_keeps_values_fixed():
    cur = Curriculum(100, CurriculumConfig(enabled=False), rng=0)
    np.testing.assert_array_equal(cur.v_max_j, 3.0)
    np.testing.assert_array_equal(cur.h_max_j, 0.1)
    p = cur.update(np.arange(100), 1000, 1000, np.full(100, 5.0))
    np.testing.assert_array_equal(p, 1)  # scored, but nothing moves
    np.testing.assert_array_equal(cur.v_cmd, 0.5)
    np.testing.assert_array_equal(cur.h, 0.0)


def test_state_round_trip():
    cur = Curriculum(32, rng=5)
    cur.update(np.arange(0, 32, 2), 1000, 1000, 2.0)
    state = json.loads(json.dumps(cur.state_dict()))  # plain python all the way down
    other = Curriculum(32, rng=123)
    other.load_state_dict(state)
    for name in ("v_cmd", "h", "v_max_j", "h_max_j", "reached_v", "reached_h"):
        np.testing.assert_array_equal(getattr(other, name), getattr(cur, name))
    # the rng state travels too: both continue identically
    for c in (cur, other):
        c.update(np.arange(32), 1000, 1000, 2.0)
    np.testing.assert_array_equal(other.v_cmd, cur.v_cmd)
    with pytest.raises(ValueError, match="n_env=32.*n_env=16"):
        Curriculum(16).load_state_dict(state)
    bad = dict(state, h=state["h"][:-1])
    with pytest.raises(ValueError, match="h has shape"):
        Curriculum(32).load_state_dict(bad)


def test_stats_and_plot(tmp_path):
    cur = Curriculum(1024, rng=0)
    for _ in range(10):
        cur.update(np.arange(1024), 1000, 1000, cur.v_cmd + 1.0)
    s = cur.stats()
    assert s["limited_share"] == pytest.approx(0.64, abs=0.01)
    assert s["v_cmd_mean"] == pytest.approx(cur.v_cmd.mean())
    assert s["v_cmd_p10"] <= s["v_cmd_p50"] <= s["v_cmd_p90"] <= s["v_cmd_max"] <= 3.0
    assert s["h_p50"] == pytest.approx(np.median(cur.h))
    assert all(isinstance(x, float) for x in s.values())
    path = cur.plot(tmp_path / "fig5.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_config_errors():
    with pytest.raises(ValidationError, match="sigma"):
        CurriculumConfig(sigma=1.5)
    with pytest.raises(ValidationError, match="v_init"):
        CurriculumConfig(v_init=4.0)
    with pytest.raises(ValidationError, match="len_fail"):
        CurriculumConfig(len_fail=0.95)
    with pytest.raises(ValidationError, match="v_stepp"):
        CurriculumConfig(v_stepp=0.3)


def test_focus_holds_a_fixed_share_at_the_target():
    cfg = CurriculumConfig(focus_share=0.25, focus_v=(2.0, 2.4), focus_h=(0.05, 0.07))
    cur = Curriculum(512, cfg, rng=0)
    assert cur.focus.sum() == 128
    # the same envs in every run, whatever the training seed; spread over the 4 terrain kinds
    np.testing.assert_array_equal(Curriculum(512, cfg, rng=9).focus, cur.focus)
    assert np.bincount(np.flatnonzero(cur.focus) % 4, minlength=4).min() >= 20
    f = cur.focus
    for _ in range(5):  # every episode a success: eq. 6 would raise the command, not here
        cur.update(np.arange(512), 1000, 1000, cur.v_cmd + 1.0)
        assert ((cur.v_cmd[f] >= 2.0) & (cur.v_cmd[f] <= 2.4)).all()
        assert ((cur.h[f] >= 0.05) & (cur.h[f] <= 0.07)).all()
    assert np.unique(cur.v_cmd[f]).size == 128  # drawn per env, not one value
    # the other envs follow eq. 6: five successes of 0.3 +- 0.1 each, up to their caps
    assert (cur.v_cmd[~f] >= np.minimum(1.5, cur.v_max_j[~f]) - 1e-12).all()


def test_focus_off_changes_nothing():
    a, b = Curriculum(64, rng=3), Curriculum(64, CurriculumConfig(focus_share=0.0), rng=3)
    for cur in (a, b):
        for _ in range(3):
            cur.update(np.arange(64), 1000, 1000, cur.v_cmd)
    np.testing.assert_array_equal(a.v_cmd, b.v_cmd)
    np.testing.assert_array_equal(a.h, b.h)
    assert not b.focus.any()


def test_focus_on_resume():
    # a state from a run without focus: the focused envs move to the focus at once
    plain = Curriculum(64, rng=1)
    plain.update(np.arange(64), 1000, 1000, 0.0)  # all fail: low commands
    cfg = CurriculumConfig(focus_share=0.5)
    cur = Curriculum(64, cfg, rng=2)
    cur.load_state_dict(plain.state_dict())
    f = cur.focus
    assert ((cur.v_cmd[f] >= 2.0) & (cur.h[f] >= 0.05)).all()
    np.testing.assert_array_equal(cur.v_cmd[~f], plain.v_cmd[~f])
    # a state of the same config resumes exactly
    cur.update(np.arange(0, 64, 3), 1000, 1000, 1.0)
    other = Curriculum(64, cfg, rng=5)
    other.load_state_dict(cur.state_dict())
    np.testing.assert_array_equal(other.v_cmd, cur.v_cmd)
    for c in (cur, other):
        c.update(np.arange(64), 1000, 1000, 2.0)
    np.testing.assert_array_equal(other.v_cmd, cur.v_cmd)
    np.testing.assert_array_equal(other.h, cur.h)


def test_focus_config_errors():
    with pytest.raises(ValidationError, match="focus_share"):
        CurriculumConfig(focus_share=1.5)
    with pytest.raises(ValidationError, match=r"focus_v=\(2.5, 2.0\)"):
        CurriculumConfig(focus_v=(2.5, 2.0))
    with pytest.raises(ValidationError, match=r"focus_h=.*<= 0.1"):
        CurriculumConfig(focus_h=(0.05, 0.2))
