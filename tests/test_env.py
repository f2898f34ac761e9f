"""LocomotionEnv on the CPU (C MuJoCo backend, a few envs): layout, physics, rewards, resets, rsl-rl."""

import copy
import math
import re
import warnings

import numpy as np
import pytest
import torch
import warp as wp

import tasks
from tasks.rewards import REWARD_TERMS

N = 4
FLAT = {"domain_rand.push_robots": False, "env.seed": 3}


@pytest.fixture(scope="module")
def env():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return tasks.make("a1_flat", num_envs=N, device="cpu", **FLAT)


def quat_rotate_inv(q, v):
    """Rotate v (..., 3) by the inverse of xyzw quaternion q (..., 4)."""
    xyz, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(-xyz, v)
    return v + w * t + np.cross(-xyz, t)


def axis_angle_quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([axis * math.sin(angle / 2), [math.cos(angle / 2)]])


def test_observation_shapes_and_layout(env):
    obs, _ = env.reset()
    assert set(obs.keys()) == {"policy", "critic"}
    assert obs["policy"].shape == (N, 48) and env.num_obs == 48
    assert obs["critic"].shape == (N, 54) and env.num_privileged_obs == 54
    assert env.num_actions == 12 and env.max_episode_length == 1000
    assert env.get_observations() is obs
    crit = obs["critic"]
    q = env.joint_q[:, 7:]
    qd = env.joint_qd[:, 6:]
    default = torch.tensor(env.robot.default_dof_pos)
    torch.testing.assert_close(crit[:, 12:24], q - default)
    torch.testing.assert_close(crit[:, 24:36], qd * 0.05)
    torch.testing.assert_close(crit[:, 36:48], torch.zeros(N, 12))  # no action yet
    cmd = env.commands_t
    torch.testing.assert_close(crit[:, 9:12], cmd[:, :3] * torch.tensor([2.0, 2.0, 0.25]))
    # policy = critic + bounded noise (legged_gym amplitudes)
    noise = (obs["policy"] - crit[:, :48]).abs()
    assert (noise[:, :3] <= 0.2 + 1e-6).all() and (noise[:, 9:12] == 0).all() and (noise[:, 36:] == 0).all()
    assert (noise[:, 24:36] <= 1.5 * 0.05 + 1e-6).all() and noise.sum() > 0
    torch.testing.assert_close(crit[:, 48], wp.to_torch(env.friction))  # privileged: friction
    assert env.body_q.shape == (N, len(env.body_names), 7)
    assert env.body_names[0] == "base" and sum("foot" in b for b in env.body_names) == 4


def test_projected_gravity_after_tilt(env):
    env.reset()
    q = axis_angle_quat([1.0, 0.5, 0.0], 0.4)
    env.joint_q[:, 3:7] = torch.tensor(q, dtype=torch.float32)
    crit = env.refresh()["critic"]
    expected = quat_rotate_inv(q, np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(crit[:, 6:9].numpy(), np.tile(expected, (N, 1)), atol=1e-5)
    assert crit[0, 7] != 0.0  # tilted about x -> gravity has a y component


def test_body_frame_velocities(env):
    env.reset()
    q = axis_angle_quat([0.0, 0.0, 1.0], math.pi / 2)  # yaw 90 deg
    env.joint_q[:, 3:7] = torch.tensor(q, dtype=torch.float32)
    env.joint_qd[:, 0:3] = torch.tensor([1.0, 0.0, 0.0])  # world frame
    env.joint_qd[:, 3:6] = torch.tensor([0.2, 0.0, 0.5])
    crit = env.refresh()["critic"]
    np.testing.assert_allclose(crit[:, 0:3].numpy(), np.tile([0.0, -2.0, 0.0], (N, 1)), atol=1e-5)  # x2 scale
    np.testing.assert_allclose(crit[:, 3:6].numpy(), np.tile([0.0, -0.05, 0.125], (N, 1)), atol=1e-5)  # x0.25


def test_stands_two_seconds_with_zero_actions(env):
    env.reset()
    zeros = torch.zeros(N, 12)
    heights = []
    for _ in range(100):  # 2 s at 50 Hz
        _, rew, done, extras = env.step(zeros)
        assert not done.any(), "nothing may terminate while standing"
        assert torch.isfinite(rew).all()
        heights.append(env.base_pos_t[:, 2].clone())
    h = torch.stack(heights[25:])  # after 0.5 s of settling
    assert (h > 0.19).all() and (h < 0.32).all(), (h.min(), h.max())
    assert h[-1].std() < 0.03
    assert set(extras) >= {"time_outs", "log"}
    assert "Episode_Reward/tracking_lin_vel" in extras["log"]


def test_shifted_episodes_are_left_out_of_the_episode_means(env):
    env.reset()
    zeros = torch.zeros(N, 12)
    before = {k: v.clone() for k, v in env.step(zeros)[3]["log"].items() if k.startswith("Episode_Reward/")}
    env.episode_length_buf = torch.tensor([0, 995, 0, 0], dtype=torch.int32)  # as init_at_random_ep_len does
    for _ in range(6):
        _, _, done, extras = env.step(zeros)
        if done[1]:
            break
    assert done[1] and not done[[0, 2, 3]].any(), "env 1 times out after 5 more steps"
    assert not extras["whole_episodes"].any()  # its episode began part-way
    for key, value in before.items():  # its part of an episode did not move the means
        torch.testing.assert_close(extras["log"][key], value, equal_nan=True)
    env._episode_length_t[2] = int(env.max_episode_length)  # a whole episode's last step (no shift mark)
    _, _, done, extras = env.step(zeros)
    assert done[2] and not done[1]
    assert extras["whole_episodes"].tolist() == [0.0, 0.0, 1.0, 0.0]
    assert torch.isfinite(extras["log"]["Episode_Reward/tracking_lin_vel"])
    assert extras["log"]["Episode_Reward/tracking_lin_vel"] > 0  # the standing robot tracked some command


def test_raw_physics_baseline_restarts_from_the_env_states(env):
    from tasks.benchmark import constraint_rows_report, raw_physics_stepper

    assert constraint_rows_report(env, lambda: None) is None  # C MuJoCo: no MuJoCo Warp rows to report
    env.reset()
    env.step(torch.rand(N, 12) - 0.5)
    start = (wp.clone(env.state.joint_q), wp.clone(env.state.joint_qd))
    env.step(torch.rand(N, 12) - 0.5)
    torques = wp.clone(env.control.joint_f)
    raw = raw_physics_stepper(env, [torques], [start])
    ends = []
    for _ in range(2):  # each call starts over from `start`: the same end state twice
        raw()
        ends.append(env.state.joint_q.numpy().copy())
    np.testing.assert_array_equal(ends[0], ends[1])
    assert np.abs(ends[0] - start[0].numpy()).max() > 1e-6  # and it did step
    with pytest.raises(ValueError, match="2 states for 1 torque sets"):
        raw_physics_stepper(env, [torques], [start, start])
    env.reset()


def _reward_inputs(env, rng):
    """Write a crafted state into the env buffers; return the numpy copies used by the reference."""
    n, a = env.num_envs, env.num_actions
    s = {}
    quat = np.stack([axis_angle_quat(rng.normal(size=3), rng.uniform(0.1, 0.6)) for _ in range(n)])
    jq = env.joint_q
    jq[:, 0:3] = torch.tensor(rng.uniform(-1, 1, (n, 3)) + [0, 0, 0.6], dtype=torch.float32)
    jq[:, 3:7] = torch.tensor(quat, dtype=torch.float32)
    jq[:, 7:] = torch.tensor(env.robot.default_dof_pos + rng.uniform(-1.5, 1.5, (n, a)), dtype=torch.float32)
    env.joint_qd[:] = torch.tensor(rng.uniform(-2, 2, (n, 18)), dtype=torch.float32)
    env.refresh()
    s["q"] = env.joint_q[:, 7:].numpy().copy()
    s["qd"] = env.joint_qd[:, 6:].numpy().copy()
    s["v"] = quat_rotate_inv(env.base_quat_t.numpy(), env.joint_qd[:, 0:3].numpy())
    s["w"] = quat_rotate_inv(env.base_quat_t.numpy(), env.joint_qd[:, 3:6].numpy())
    s["g"] = quat_rotate_inv(env.base_quat_t.numpy(), np.array([0.0, 0.0, -1.0]))
    s["z"] = env.joint_q[:, 2].numpy().copy()
    cmd = np.array([[0.5, 0.1, 0.2, 0.0], [0.05, 0.0, -0.3, 0.0], [-0.7, 0.6, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    env.commands_t[:] = torch.tensor(cmd, dtype=torch.float32)
    s["cmd"] = cmd
    for name in ("torques", "actions", "last_actions", "last_qd"):
        scale = 40.0 if name == "torques" else 3.0
        val = rng.uniform(-scale, scale, (n, a)).astype(np.float32)
        wp.to_torch(getattr(env, name))[:] = torch.from_numpy(val)
        s[name] = val
    rows = env.contact_rows
    force = rng.uniform(-3, 3, (n * rows, 3)).astype(np.float32)
    force[:: rows + 1] = 0.0  # some rows without contact
    force[rows * 1 + env.n_term + env.n_pen, :] = [200.0, 0.0, 2.0]  # a stumbling, over-force foot
    wp.to_torch(env.contact_sensor.total_force)[:] = torch.from_numpy(force)
    s["force"] = force.reshape(n, rows, 3)
    air = rng.uniform(0, 0.8, (n, env.n_feet)).astype(np.float32)
    air[:, 1] = 0.0
    last = rng.integers(0, 2, (n, env.n_feet)).astype(np.int32)
    wp.to_torch(env.feet_air_time)[:] = torch.from_numpy(air)
    wp.to_torch(env.last_contacts)[:] = torch.from_numpy(last)
    s["air"], s["last_contacts"] = air, last
    term = np.array([0, 1, 0, 0], np.int32)
    wp.to_torch(env.terminated)[:] = torch.from_numpy(term)
    s["terminated"] = term
    wp.to_torch(env.dones)[:] = torch.from_numpy(term.astype(np.float32))  # env 1's step ends its episode
    s["dones"] = term.astype(np.float32)
    pb_prev = rng.uniform(0, 1, (n, 3)).astype(np.float32)
    pb_valid = np.array([1, 1, 0, 1], np.int32)  # env 2: first step after a reset
    wp.to_torch(env.pb_prev)[:] = torch.from_numpy(pb_prev)
    wp.to_torch(env.pb_valid)[:] = torch.from_numpy(pb_valid)
    s["pb_prev"], s["pb_valid"] = pb_prev, pb_valid
    wp.to_torch(env.invalid).zero_()
    return s


def _reference_phis(env, s):
    """PBRS potentials [orientation, base height, joint regularisation] of the state in s (NumPy)."""
    cfg = env.cfg.rewards
    sig = cfg.pbrs_sigma
    q = s["q"]
    ori = np.exp(-(s["g"][:, :2] ** 2).sum(1) / sig)
    height = np.exp(-(((s["z"] - 0.0 - cfg.base_height_target) * cfg.pbrs_base_height_scale) ** 2) / sig)

    def sq(x):
        return np.exp(-(x**2) / sig)

    joint = (sq(q[:, 0]) + sq(q[:, 5]) + sq(q[:, 1] - q[:, 6]) + sq(q[:, 2] + q[:, 7])) / 4
    return np.stack([ori, height, joint], 1)


def _reference_terms(env, s):
    cfg, info, dt = env.cfg.rewards, env.robot, env.dt
    nt, npn, nf = env.n_term, env.n_pen, env.n_feet
    f = s["force"]
    feet = f[:, nt + npn :, :]
    cmd_xy = np.linalg.norm(s["cmd"][:, :2], axis=1)
    contact = feet[..., 2] > 1.0
    filt = contact | (s["last_contacts"] != 0)
    first = (s["air"] > 0) & filt
    air = ((s["air"] + dt - cfg.feet_air_time_target) * first).sum(1) * (cmd_xy > 0.1)
    mid, half = 0.5 * (info.pos_lower + info.pos_upper), 0.5 * (info.pos_upper - info.pos_lower)
    lo, hi = mid - half * cfg.soft_dof_pos_limit, mid + half * cfg.soft_dof_pos_limit
    q, qd, tau = s["q"], s["qd"], s["torques"]
    ref = {
        "tracking_lin_vel": np.exp(-((s["cmd"][:, :2] - s["v"][:, :2]) ** 2).sum(1) / cfg.tracking_sigma),
        "tracking_ang_vel": np.exp(-((s["cmd"][:, 2] - s["w"][:, 2]) ** 2) / cfg.tracking_sigma),
        "lin_vel_z": s["v"][:, 2] ** 2,
        "ang_vel_xy": (s["w"][:, :2] ** 2).sum(1),
        "orientation": (s["g"][:, :2] ** 2).sum(1),
        "torques": (tau**2).sum(1),
        "dof_vel": (qd**2).sum(1),
        "dof_acc": (((s["last_qd"] - qd) / dt) ** 2).sum(1),
        "base_height": (s["z"] - 0.0 - cfg.base_height_target) ** 2,
        "feet_air_time": air,
        "collision": (np.linalg.norm(f[:, nt : nt + npn], axis=2) > 0.1).sum(1),
        "action_rate": ((s["last_actions"] - s["actions"]) ** 2).sum(1),
        "termination": s["terminated"].astype(float),
        "stand_still": np.abs(q - info.default_dof_pos).sum(1) * (cmd_xy < 0.1),
        "feet_stumble": (np.linalg.norm(feet[..., :2], axis=2) > 5 * np.abs(feet[..., 2])).any(1),
        "dof_pos_limits": (np.clip(lo - q, 0, None) + np.clip(q - hi, 0, None)).sum(1),
        "dof_vel_limits": np.clip(np.abs(qd) - info.velocity_limit * cfg.soft_dof_vel_limit, 0, 1).sum(1),
        "torque_limits": np.clip(np.abs(tau) - info.effort_limit * cfg.soft_torque_limit, 0, None).sum(1),
        "feet_contact_forces": np.clip(np.linalg.norm(feet, axis=2) - cfg.max_contact_force, 0, None).sum(1),
        "no_fly": ((feet[..., 2] > 0.1).sum(1) == 1).astype(float),
    }
    mask = (s["pb_valid"] != 0) & (s["dones"] == 0)
    delta = (_reference_phis(env, s) - s["pb_prev"]) / dt * mask[:, None]
    for i, name in enumerate(("ori_pb", "base_height_pb", "joint_reg_pb")):
        ref[name] = delta[:, i]
    return {k: np.asarray(v, np.float64) for k, v in ref.items()}


def test_each_reward_term_matches_reference(env):
    env.reset()
    s = _reward_inputs(env, np.random.default_rng(0))
    ref = _reference_terms(env, s)
    weights = wp.to_torch(env.reward_weights)
    saved = weights.clone()
    only_pos = env.cfg.rewards.only_positive_rewards
    try:
        weights.fill_(1.0)
        env.cfg.rewards.only_positive_rewards = False
        env._compute_rewards()
        got = wp.to_torch(env.term_values).numpy()
        for t, name in enumerate(REWARD_TERMS):
            np.testing.assert_allclose(got[:, t], ref[name], rtol=2e-4, atol=1e-5, err_msg=name)
        assert ref["feet_stumble"][1] == 1 and ref["feet_contact_forces"][1] > 0 and ref["termination"][1] == 1
        total = sum(ref[k] for k in REWARD_TERMS)
        np.testing.assert_allclose(env.rew_buf.numpy(), total, rtol=2e-4, atol=1e-4)
        # bookkeeping the kernel updates for the next step
        np.testing.assert_allclose(wp.to_torch(env.last_actions).numpy(), s["actions"])
        np.testing.assert_allclose(wp.to_torch(env.last_qd).numpy(), s["qd"], rtol=1e-6)
        np.testing.assert_allclose(wp.to_torch(env.pb_prev).numpy(), _reference_phis(env, s), rtol=1e-5, atol=1e-6)
        assert (wp.to_torch(env.pb_valid).numpy() == 1).all()
        assert ref["ori_pb"][2] == 0.0 and ref["ori_pb"][1] == 0.0 and ref["ori_pb"][0] != 0.0  # the masks
    finally:
        weights.copy_(saved)
        env.cfg.rewards.only_positive_rewards = only_pos


def test_disabled_terms_contribute_zero_and_weights_scale_by_dt(env):
    env.reset()
    s = _reward_inputs(env, np.random.default_rng(1))
    ref = _reference_terms(env, s)
    weights = wp.to_torch(env.reward_weights)
    saved = weights.clone()
    try:
        w = np.zeros(len(REWARD_TERMS), np.float32)
        on = {"tracking_lin_vel": 1.0, "torques": -2e-4, "termination": -5.0}
        for name, value in on.items():
            w[REWARD_TERMS.index(name)] = value * env.dt
        weights.copy_(torch.from_numpy(w))
        env._compute_rewards()
        got = wp.to_torch(env.term_values).numpy()
        for t, name in enumerate(REWARD_TERMS):
            if name in on:
                np.testing.assert_allclose(got[:, t], on[name] * env.dt * ref[name], rtol=2e-4, atol=1e-7)
            else:
                assert (got[:, t] == 0.0).all(), name
        # only_positive_rewards: the clipped sum, then the termination term
        pos = np.maximum(env.dt * (ref["tracking_lin_vel"] - 2e-4 * ref["torques"]), 0.0)
        np.testing.assert_allclose(env.rew_buf.numpy(), pos - 5.0 * env.dt * ref["termination"], rtol=2e-4, atol=1e-6)
    finally:
        weights.copy_(saved)


def test_config_weights_are_scaled_by_dt(env):
    w = wp.to_torch(env.reward_weights).numpy()
    assert w[REWARD_TERMS.index("torques")] == pytest.approx(-2e-4 * 0.02)
    assert w[REWARD_TERMS.index("orientation")] == 0.0
    assert "orientation" not in env.reward_names and "torques" in env.reward_names


def test_reset_touches_only_done_envs(env):
    env.reset()
    zeros = torch.zeros(N, 12)
    for _ in range(5):
        env.step(zeros)
    before_q, before_qd = env.joint_q.clone(), env.joint_qd.clone()
    before_len = env.episode_length_buf.clone()
    done = torch.tensor([False, True, False, False])
    wp.to_torch(env.done_mask).copy_(done)
    env._reset_done(first=False)
    after_q, after_qd = env.joint_q, env.joint_qd
    assert torch.equal(after_q[~done], before_q[~done]) and torch.equal(after_qd[~done], before_qd[~done])
    assert torch.equal(env.episode_length_buf[~done], before_len[~done]) and env.episode_length_buf[1] == 0
    assert not torch.equal(after_q[1], before_q[1])
    origin = env.env_origins[1]
    torch.testing.assert_close(after_q[1, :3], origin + torch.tensor([0.0, 0.0, 0.42]))
    ratio = after_q[1, 7:] / torch.tensor(env.robot.default_dof_pos)
    assert ((ratio >= 0.5 - 1e-6) & (ratio <= 1.5 + 1e-6)).all()
    assert (after_qd[1, :6].abs() <= 0.5).all() and (after_qd[1, 6:] == 0).all()


def test_time_outs_flagged_and_only_that_env_resets(env):
    env.reset()
    zeros = torch.zeros(N, 12)
    env.step(zeros)
    env.episode_length_buf[2] = env.max_episode_length  # the next step passes the limit
    len_before = env.episode_length_buf.clone()
    _, _, done, extras = env.step(zeros)
    assert done.tolist() == [0.0, 0.0, 1.0, 0.0]
    assert extras["time_outs"].tolist() == [0.0, 0.0, 1.0, 0.0]
    assert env.episode_length_buf[2] == 0
    assert torch.equal(env.episode_length_buf[[0, 1, 3]], len_before[[0, 1, 3]] + 1)
    assert float(extras["log"]["Episode_Termination/time_out"]) == 1.0
    # rsl-rl assigns a new tensor to episode_length_buf; it must land in the shared buffer
    env.episode_length_buf = torch.full((N,), 7, dtype=torch.int64)
    assert wp.to_torch(env.episode_length).tolist() == [7] * N


def test_base_contact_terminates(env):
    env.reset()
    zeros = torch.zeros(N, 12)
    env.step(zeros)
    env.joint_q[0, 3:7] = torch.tensor(axis_angle_quat([1, 0, 0], math.pi), dtype=torch.float32)  # upside down
    env.joint_q[0, 2] = 0.1
    done = None
    for _ in range(10):
        _, _, done, extras = env.step(zeros)
        if done[0]:
            break
    assert done[0] == 1.0 and extras["time_outs"][0] == 0.0


def test_same_seed_same_trajectory(env):
    gen = torch.Generator().manual_seed(0)
    actions = [torch.randn(N, 12, generator=gen) for _ in range(15)]

    def rollout(e):
        obs, _ = e.reset()
        out = [obs["policy"].clone()]
        for a in actions:
            obs, rew, _, _ = e.step(a)
            out.append(torch.cat([obs["policy"], rew[:, None]], 1).clone())
        return torch.stack(out[1:])

    first = rollout(env)
    assert torch.equal(first, rollout(env))  # reset() restarts everything
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fresh = tasks.make("a1_flat", num_envs=N, device="cpu", **FLAT)
    assert torch.equal(first, rollout(fresh))


def test_bad_actions(env):
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(4, 12\)"):
        env.step(torch.zeros(N, 11))
    with pytest.raises(TypeError, match="float32"):
        env.step(torch.zeros(N, 12, dtype=torch.float64))
    with pytest.raises(TypeError, match="torch.Tensor"):
        env.step(np.zeros((N, 12), np.float32))
    a = torch.zeros(N, 12)
    a[0, 3] = float("nan")
    a[1, :] = float("inf")
    obs, rew, _, extras = env.step(a)
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert float(extras["log"]["Metrics/nan_action_entries"]) == 13.0
    assert torch.equal(obs["critic"][:2, 36:48], torch.zeros(2, 12))  # non-finite actions act as 0


def test_nonfinite_state_is_reset_and_counted(env, monkeypatch):
    env.reset()
    physics = env._physics

    def diverging_physics():
        physics()
        env.joint_qd[2, 7] = float("nan")

    monkeypatch.setattr(env, "_physics", diverging_physics)
    obs, rew, done, extras = env.step(torch.zeros(N, 12))
    assert done.tolist() == [0.0, 0.0, 1.0, 0.0] and extras["time_outs"][2] == 0.0
    assert float(extras["log"]["Metrics/nonfinite_resets"]) == 1.0
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()
    assert rew[2] == 0.0 and torch.isfinite(env.joint_qd).all()


def test_rsl_rl_runner_one_iteration(env, tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    env.reset()
    train_cfg = {
        "num_steps_per_env": 4,
        "save_interval": 100,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 1, "num_mini_batches": 1},
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": [16],
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 1.0},
        },
        "critic": {"class_name": "MLPModel", "hidden_dims": [16]},
    }
    runner = OnPolicyRunner(env, train_cfg, log_dir=str(tmp_path), device="cpu")
    runner.learn(num_learning_iterations=1, init_at_random_ep_len=True)
    assert env.episode_length_buf.max() > 4


def test_rough_terrain_task():
    over = {"terrain.num_rows": 3, "terrain.num_cols": 2, "terrain.max_init_terrain_level": 2, "env.seed": 1}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rough = tasks.make("a1", num_envs=2, device="cpu", **over)
    obs = rough.get_observations()
    assert obs["policy"].shape == (2, 235) and obs["critic"].shape == (2, 241)
    # base spawns 0.42 m above its terrain origin: height obs = (0.42 - 0.5 - (h - z0)) * 5 near the centre
    origin = rough.env_origins
    torch.testing.assert_close(rough.base_pos_t[:, 2], origin[:, 2] + 0.42)
    for _ in range(10):
        obs, rew, done, extras = rough.step(torch.zeros(2, 12))
    assert torch.isfinite(obs["policy"]).all()
    assert (obs["policy"][:, 48:].abs() <= 5.0 + 1e-5).all()
    assert "Curriculum/terrain_level" in extras["log"]
    h_above = rough.base_pos_t[:, 2] - rough.scanner.heights_at(rough.base_pos_t[:, :2])
    assert (h_above > 0.15).all() and (h_above < 0.4).all()


def test_height_scan_observation_follows_the_base_yaw():
    """The policy's 187 height columns are legged_gym's: clip(base z - 0.5 - h, -1, 1) x 5 at the 17 x 11 grid
    (x outer) rotated by the base's yaw, here checked against heights looked up at hand-rotated points."""
    over = {"terrain.num_rows": 3, "terrain.num_cols": 2, "terrain.max_init_terrain_level": 2, "env.seed": 1,
            "noise.add_noise": False}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rough = tasks.make("a1", num_envs=2, device="cpu", **over)
    # the top level: a slope and stairs
    rough.load_state_dict({"curriculum": {"levels": torch.full((2,), 2),
                                          "generator": rough.curriculum.generator.get_state()}})
    yaws = torch.tensor([math.pi / 2, 0.5])
    q = wp.to_torch(rough.state.joint_q).view(2, -1)
    q[:, 3:7] = torch.stack([torch.zeros(2), torch.zeros(2), (yaws / 2).sin(), (yaws / 2).cos()], 1)  # xyzw
    q[:, 0] += 2.5  # off the tile's central platform
    obs = rough.refresh()
    xs, ys = torch.linspace(-0.8, 0.8, 17), torch.linspace(-0.5, 0.5, 11)
    gx, gy = torch.meshgrid(xs, ys, indexing="ij")
    body = torch.stack([gx.flatten(), gy.flatten()], 1)  # (187, 2)
    cos, sin = yaws.cos()[:, None], yaws.sin()[:, None]
    world = torch.stack([cos * body[:, 0] - sin * body[:, 1], sin * body[:, 0] + cos * body[:, 1]], 2)
    world = world + rough.base_pos_t[:, None, :2]
    h = rough.scanner.heights_at(world.reshape(-1, 2)).reshape(2, -1)
    expected = ((rough.base_pos_t[:, 2:3] - 0.5 - h).clamp(-1.0, 1.0) * 5.0)
    torch.testing.assert_close(obs["policy"][:, 48:], expected, atol=1e-4, rtol=0)
    assert (expected.std(dim=1) > 0.05).all()  # the robots stand on uneven ground: the check can tell


def test_gait_clock_observation():
    """observations.gait_clock appends [sin, cos](2 pi t / period) after the actions, noise-free, and shifts the
    privileged terms; the pbrs layout refuses it."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        e = tasks.make("a1_flat", num_envs=2, device="cpu", **FLAT, **{"observations.gait_clock": True,
                                                                        "observations.gait_period": 0.8})
    obs, _ = e.reset()
    assert e.num_obs == 50 and obs["policy"].shape == (2, 50) and obs["critic"].shape == (2, 56)
    for _ in range(7):
        obs, *_ = e.step(torch.zeros(2, 12))
    t = e._episode_length_t.to(torch.float32) * e.dt
    p = 2.0 * math.pi * torch.remainder(t / 0.8, 1.0)
    assert (e._episode_length_t > 0).all()
    torch.testing.assert_close(obs["critic"][:, 48:50], torch.stack([p.sin(), p.cos()], 1), atol=1e-5, rtol=0)
    torch.testing.assert_close(obs["policy"][:, 48:50], obs["critic"][:, 48:50])  # no noise on the clock
    torch.testing.assert_close(obs["critic"][:, 50], wp.to_torch(e.friction))  # privileged terms after it
    with pytest.raises(ValueError, match="gait_clock applies to the legged_gym layout"):
        tasks.make("humanoid", num_envs=1, device="cpu", **{"observations.gait_clock": True})


def test_cpu_backend_divergence_resets_every_env(env, monkeypatch):
    # C MuJoCo resets its whole MjData (all envs of the shared world) when a step diverges
    env.reset()
    physics = env._physics

    def diverged():
        physics()
        env._cpu_diverged = True

    monkeypatch.setattr(env, "_physics", diverged)
    obs, _, done, extras = env.step(torch.zeros(N, 12))
    assert done.tolist() == [1.0] * N and float(extras["log"]["Metrics/nonfinite_resets"]) == N
    assert torch.isfinite(obs["policy"]).all()


def test_domain_randomization_reaches_mujoco():
    over = {"domain_rand.randomize_base_mass": True, "domain_rand.added_mass_range": (1.0, 2.0), "env.seed": 5}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        e = tasks.make("a1_flat", num_envs=2, device="cpu", **over)
    friction = wp.to_torch(e.friction).numpy()
    added = wp.to_torch(e.added_mass).numpy()
    assert ((friction >= 0.5) & (friction <= 1.25)).all() and friction[0] != friction[1]
    assert ((added >= 1.0) & (added <= 2.0)).all()
    m = e.solver.mj_model
    geom_mu = m.geom_friction[:, 0]
    for f in friction:  # every robot geom carries its env's friction, and outranks the ground
        assert np.isclose(geom_mu, f, atol=1e-6).sum() == e.robot.shapes_per_env
    assert (m.geom_priority[np.isclose(geom_mu, friction[0], atol=1e-6)] == 1).all()
    base_mass = 6.0 + 0.001  # A1 trunk + imu link
    np.testing.assert_allclose(np.sort(m.body_mass[m.body_mass > 5.0]), np.sort(base_mass + added), rtol=1e-5)
    assert float(e.get_observations()["critic"][0, 49]) == pytest.approx(added[0])


def test_motor_strength_draws_leave_friction_and_mass_draws_as_they_were():
    """randomize_domain draws motor strengths last, so turning them on keeps a run's frictions and masses."""
    from tasks.env_build import randomize_domain

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        e = tasks.make("a1_flat", num_envs=3, device="cpu")
    draws = {}
    for strength in (False, True):
        cfg = copy.deepcopy(e.cfg)
        dr = cfg.domain_rand
        dr.randomize_friction = dr.randomize_base_mass = True
        dr.randomize_motor_strength = strength
        dr.motor_strength_range = (0.8, 1.2)
        with wp.ScopedDevice("cpu"):
            draws[strength] = [wp.to_torch(a).numpy().copy() for a in
                               randomize_domain(e.model, cfg, e.robot, 3, e._robot_shape_count, seed=11)]
    np.testing.assert_array_equal(draws[False][0], draws[True][0])  # friction
    np.testing.assert_array_equal(draws[False][1], draws[True][1])  # added base mass
    assert (draws[False][2] == 1.0).all() and not (draws[True][2] == 1.0).all()
    assert ((draws[True][2] >= 0.8) & (draws[True][2] <= 1.2)).all()


@pytest.mark.skipif(not wp.is_cuda_available(), reason="needs CUDA")
@pytest.mark.parametrize("task", ["a1_flat", "a1"])
def test_cuda_step_is_graphed_and_never_synchronises(task):
    n = 64
    over = {"terrain.num_rows": 3, "terrain.num_cols": 2, "terrain.max_init_terrain_level": 2} if task == "a1" else {}
    e = tasks.make(task, num_envs=n, device="cuda:0", **FLAT, **over)
    assert e.backend == "warp" and e._graph is not None
    obs = e.get_observations()
    assert obs["policy"].is_cuda and obs["policy"].data_ptr() == wp.to_torch(e._obs[e._obs_slot]).data_ptr()
    zeros = torch.zeros(n, 12, device="cuda:0")
    e.step(zeros)
    torch.cuda.set_sync_debug_mode("error")  # any synchronising torch op in step() raises
    try:
        for _ in range(100):
            obs, rew, done, extras = e.step(zeros)
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    if task == "a1_flat":
        z = e.base_pos_t[:, 2]
        assert not done.any() and ((z > 0.19) & (z < 0.32)).all(), (z.min(), z.max())


@pytest.mark.parametrize("task", ["humanoid", "a1"])
def test_mujoco_warp_has_a_constraint_row_for_every_contact_slot(task):
    """MuJoCo Warp's default (64 rows without a heightfield) overflowed for the humanoid on the GPU."""
    from tasks.env_build import constraint_rows
    from tasks.precompile import LaunchRecorder

    over = {"terrain.num_rows": 2, "terrain.num_cols": 2, "terrain.max_init_terrain_level": 1} if task == "a1" else {}
    with LaunchRecorder():  # the MuJoCo Warp set-up without running its kernels on the CPU
        e = tasks.make(task, num_envs=2, device="cpu", **{"sim.backend": "warp"}, **over)
    m, cfg = e.solver.mj_model, e.cfg.sim
    assert int(m.geom_condim.max()) == 3 and cfg.cone == "pyramidal"
    assert e.solver.mjw_data.njmax == constraint_rows("pyramidal", cfg.nconmax, m.nv) == 4 * cfg.nconmax + m.nv
    assert constraint_rows("elliptic", 10, 6) == 36


def test_env_benchmark_prints_every_raw_baseline(capsys):
    from tasks import benchmark

    assert benchmark.main(["task=a1_flat", "num_envs=4", "steps=3", "warmup=1", "device=cpu"]) == 0
    out = capsys.readouterr().out
    for row in ("raw physics (env states+torques)", "raw physics (env torques replayed)", "raw physics (torques held)"):
        assert row in out
    (line,) = [row for row in out.splitlines() if row.startswith("env / raw physics")]
    ratios = [float(x) for x in re.findall(r":\s*([0-9.]+)x", line)]
    assert len(ratios) == 3 and all(r > 0 for r in ratios)
    assert "constraint rows per env" not in out  # C MuJoCo here: no MuJoCo Warp rows


def test_env_benchmark_of_several_tasks_ends_with_one_table_of_them(capsys):
    from tasks import benchmark

    assert benchmark.main(["task=a1_flat,anymal_c_flat", "num_envs=2", "steps=2", "warmup=1", "device=cpu"]) == 0
    out = capsys.readouterr().out
    steps_per_s = [float(m.replace(",", "")) for m in re.findall(r"^env\.step \(random actions\)\s+[0-9.]+\s+([0-9,]+)$",
                                                              out, re.M)]
    assert len(steps_per_s) == 2
    lines = out.splitlines()
    start = lines.index(next(line for line in lines if line.startswith("# summary: 2 envs each")))
    table = lines[start + 1:]
    assert table[0].startswith("| task | env.step |") and table[1] == "|---|---|---|---|---|---|"
    assert [row.split(" | ")[0] for row in table[2:4]] == ["| a1_flat", "| anymal_c_flat"] and len(table) == 4
    for row, fps in zip(table[2:4], steps_per_s):
        shown = float(re.search(r"ms, ([0-9.]+)k env-steps/s", row).group(1)) * 1e3
        assert abs(shown - fps) <= 0.051e3 + 1e-3 * fps
        assert sum(float(v) for v in row.rsplit(" | ", 1)[1].rstrip(" %|").split(" / ")) == pytest.approx(100, abs=0.5)


def test_env_benchmark_checks_every_task_before_building_any():
    from tasks import benchmark

    with pytest.raises(SystemExit, match="unknown task 'a2'"):
        benchmark.main(["task=a1_flat,a2", "num_envs=2", "device=cpu"])


ROUGH_SMALL = {"terrain.num_rows": 2, "terrain.num_cols": 2, "terrain.max_init_terrain_level": 0}


def test_contact_detection_choice(monkeypatch):
    """MuJoCo Warp on a heightfield takes Newton's CollisionPipeline ("auto"); a plane and C MuJoCo keep their own.

    Fresh arrays are filled with junk first: the recorder must not let set-up code read memory that
    no kernel wrote (it once failed at random in C MuJoCo on such a qpos)."""
    import ctypes

    from tasks.precompile import LaunchRecorder

    plain_empty = wp.empty

    def junk_empty(*args, **kwargs):
        arr = plain_empty(*args, **kwargs)
        if arr.device.is_cpu and arr.capacity:
            ctypes.memset(arr.ptr, 0x7E, arr.capacity)  # 8.4e37 as float32
        return arr

    monkeypatch.setattr(wp, "empty", junk_empty)
    with LaunchRecorder():  # the MuJoCo Warp set-up without running its kernels
        rough = tasks.make("a1", num_envs=2, device="cpu", **{"sim.backend": "warp"}, **ROUGH_SMALL)
        flat = tasks.make("a1_flat", num_envs=2, device="cpu", **{"sim.backend": "warp"})
        own = tasks.make("a1", num_envs=2, device="cpu", **{"sim.backend": "warp", "sim.contacts": "mujoco"},
                         **ROUGH_SMALL)
    assert rough.newton_contacts and rough.collision is not None and not rough.solver._use_mujoco_contacts
    assert not flat.newton_contacts and flat.collision is None and flat.solver._use_mujoco_contacts
    assert not own.newton_contacts and own.solver._use_mujoco_contacts
    # the feet's spheres go closed form wherever Newton's pipeline meets the heightfield (`None`: the default)
    assert rough.cfg.sim.analytic_sphere_contacts is None
    assert rough.sphere_contacts is not None and rough.sphere_contacts.spheres.shape[0] == 2 * 4
    assert flat.sphere_contacts is None and own.sphere_contacts is None
    with pytest.raises(ValueError, match="sim.contacts='newton' needs the MuJoCo Warp backend"):
        tasks.make("a1", num_envs=2, device="cpu", **{"sim.contacts": "newton"}, **ROUGH_SMALL)
    with pytest.raises(ValueError, match="sim.contacts must be"):
        tasks.make("a1", num_envs=2, device="cpu", **{"sim.contacts": "physx"}, **ROUGH_SMALL)


@pytest.mark.parametrize("mode", ["reduced", "per_triangle", "analytic_spheres"])
def test_a1_stands_on_the_heightfield_with_newton_contacts(mode):
    """MuJoCo Warp (CPU path) fed by Newton's contacts, merged in Newton's reducer, written per triangle
    (`sim.reduce_contacts=false`), or with the feet's in closed form (`sim.analytic_sphere_contacts`): the A1
    stands 1 s on the rough terrain with zero actions, every contact the solver gets is within a foot sphere's
    geometric bound (MuJoCo Warp's own reported depths of metres at step edges), and the feet carry the robot's
    weight."""
    sim = {"reduced": {"sim.analytic_sphere_contacts": False},
           "per_triangle": {"sim.reduce_contacts": False, "sim.analytic_sphere_contacts": False},
           "analytic_spheres": {"sim.analytic_sphere_contacts": True}}[mode]
    e = tasks.make("a1", num_envs=2, device="cpu", **{"sim.backend": "warp", **sim}, **ROUGH_SMALL)
    assert e.collision.narrow_phase.reduce_contacts is (mode != "per_triangle")
    assert (e.sphere_contacts is not None) is (mode == "analytic_spheres")
    zeros = torch.zeros(2, 12)
    for _ in range(50):
        _, rew, done, _ = e.step(zeros)
        assert not done.any() and torch.isfinite(rew).all()
    d = e.solver.mjw_data
    n = int(d.nacon.numpy()[0])
    assert n > 0 and d.contact.dist.numpy()[:n].min() > -0.04
    up = e.refresh()["critic"][:, 8]  # projected gravity z
    assert (up < -0.95).all(), up
    fz = e.contact_sensor.total_force.numpy().reshape(2, e.contact_rows, 3)[:, -e.n_feet:, 2].sum(1)
    weight = e.model.body_mass.numpy().reshape(2, -1).sum(1) * 9.81
    np.testing.assert_allclose(np.abs(fz) / weight, 1.0, atol=0.15)
    from tasks.benchmark import constraint_rows_report, raw_physics_stepper

    raw_physics_stepper(e)()  # the env benchmark's bare physics detects Newton's contacts too
    assert np.isfinite(e.state.body_q.numpy()).all()
    line = constraint_rows_report(e, lambda: e.step(zeros), samples=2)
    most, limit = re.search(r"max (\d+), .* of njmax (\d+); envs over it: 0 of 2", line).groups()
    assert 12 <= int(most) < int(limit)  # four feet, three rows each at least, well inside the solver's rows
    iters, cap = re.search(r"solver iterations per env \(last substep\): max (\d+), .* of at most (\d+)", line).groups()
    assert 1 <= int(iters) < int(cap)  # standing still: the Newton solver converges in a few iterations
    pairs, triangles, tri_cap, contacts, contact_cap = map(lambda v: int(v.replace(",", "")), re.search(
        r"Newton collision pipeline \(2 steps, last substep\): shape pairs max ([\d,]+), triangle pairs max "
        r"([\d,]+) of ([\d,]+), GJK candidates max [\d,]+, contacts max ([\d,]+) of ([\d,]+)"
        r"(?:, closed-form spheres max 8)?$", line).groups())
    assert ("closed-form spheres" in line) is (e.sphere_contacts is not None)
    assert contact_cap == e.contacts.rigid_contact_max and contacts >= 2 * 4  # every foot of both robots
    if e.sphere_contacts is None:
        assert pairs >= 2 * 4 and 2 * 4 <= triangles < tri_cap  # every foot over some cell
    else:  # the feet left Newton's pipeline (2026-12-22: 18 shape pairs of 26 stay); one contact each, standing
        assert triangles == 0 and contacts == 2 * 4 and pairs > 0
