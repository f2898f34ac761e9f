"""MIT Humanoid PBRS setup: 38-value observation layout, potential-based reward terms, termination rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import warp as wp

import tasks
from tasks.rewards import REWARD_TERMS

N = 2
STILL = {"domain_rand.push_robots": False, "init_state.joint_pos_scale_range": (1.0, 1.0),
         "init_state.base_vel_range": 0.0, "init_state.xy_offset_range": 0.0}
SIG = 0.5


def axis_angle_quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([axis * math.sin(angle / 2), [math.cos(angle / 2)]])


def quat_rotate_inv(q, v):
    xyz, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(-xyz, v)
    return v + w * t + np.cross(-xyz, t)


@pytest.fixture(scope="module")
def env():
    return tasks.make("humanoid", num_envs=N, device="cpu", **STILL)


def _craft(env):
    """A crafted state: tilted, moving base, non-default joints, commands, step count, foot contacts."""
    env.reset()
    quat = axis_angle_quat([1.0, 0.5, 0.0], 0.3)
    jq, jqd = env.joint_q, env.joint_qd
    jq[:, 0:3] = torch.tensor([[0.0, 0.0, 0.7], [1.0, 2.0, 0.55]])
    jq[:, 3:7] = torch.tensor(quat, dtype=torch.float32)
    q = torch.linspace(-0.4, 0.5, 10)
    jq[:, 7:] = torch.stack([q, q.flip(0)])
    jqd[:, 0:3] = torch.tensor([0.5, -0.2, 0.1])
    jqd[:, 3:6] = torch.tensor([0.3, 0.0, -0.4])
    jqd[:, 6:] = torch.linspace(-2.0, 2.0, 10)
    env.commands_t[:, :3] = torch.tensor([[1.5, 0.6, -1.0], [0.0, 0.0, 0.0]])
    env.episode_length_buf = torch.tensor([0, 35])
    force = torch.zeros(N * env.contact_rows, 3)
    feet0 = env.n_term + env.n_pen
    force[0 * env.contact_rows + feet0] = torch.tensor([0.0, 0.0, 50.0])  # env 0: left foot down
    force[1 * env.contact_rows + feet0 + 1] = torch.tensor([3.0, 0.0, 20.0])  # env 1: right foot down
    wp.to_torch(env.contact_sensor.total_force)[:] = force
    return quat


def test_layout_slices_on_crafted_state(env):
    assert env.num_obs == 38 and env.num_privileged_obs == 38 + 2 + 2
    assert env.cfg.noise.add_noise  # the task keeps noise on; this test reads the noiseless critic row
    quat = _craft(env)
    obs = env.refresh()
    crit = obs["critic"].numpy()
    z = np.array([0.7, 0.55])
    np.testing.assert_allclose(crit[:, 0], z / 0.6565, rtol=1e-5)
    v = quat_rotate_inv(quat, np.array([0.5, -0.2, 0.1]))
    w = quat_rotate_inv(quat, np.array([0.3, 0.0, -0.4]))
    g = quat_rotate_inv(quat, np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(crit[:, 1:4], np.tile(v, (N, 1)), atol=1e-5)
    np.testing.assert_allclose(crit[:, 4:7], np.tile(w, (N, 1)), atol=1e-5)
    np.testing.assert_allclose(crit[:, 7:10], np.tile(g, (N, 1)), atol=1e-5)
    np.testing.assert_allclose(crit[:, 10:13], [[1.5, 0.6, -1.0], [0.0, 0.0, 0.0]], atol=1e-6)
    # phase = frac(t / 1 s), t = steps x 0.01 s: env 0 phase 0, env 1 phase 0.35
    p = 2 * np.pi * np.array([0.0, 0.35])
    sched = np.sin(p) / (2 * np.sqrt(np.sin(p) ** 2 + 0.2**2)) + 0.5
    np.testing.assert_allclose(crit[:, 13], sched, atol=1e-5)
    np.testing.assert_allclose(crit[:, 14], np.sin(p), atol=1e-5)
    np.testing.assert_allclose(crit[:, 15], np.cos(p), atol=1e-5)
    np.testing.assert_allclose(crit[:, 16:26], env.joint_q[:, 7:].numpy(), atol=1e-6)  # absolute
    np.testing.assert_allclose(crit[:, 26:36], env.joint_qd[:, 6:].numpy(), atol=1e-6)  # unscaled
    np.testing.assert_allclose(crit[:, 36:38], [[1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(crit[:, 38], wp.to_torch(env.friction).numpy())  # privileged terms
    np.testing.assert_allclose(crit[:, 40:42], [[1.0, 0.0], [0.0, 1.0]])
    # noise: bounded by the reference amplitudes, none on commands and phase terms
    noise = np.abs(obs["policy"].numpy() - crit[:, :38])
    amp = np.concatenate([[0.05 / 0.6565], [0.1] * 3, [0.05] * 3, [0.05] * 3, [0.0] * 6, [0.005] * 10,
                          [0.01] * 10, [0.1] * 2])
    assert (noise <= amp + 1e-5).all() and (noise[:, 10:16] == 0).all() and noise.sum() > 0


def test_phase_advances_with_time_since_reset(env):
    env.reset()
    obs = env.get_observations()["critic"]
    np.testing.assert_allclose(obs[:, 14:16].numpy(), [[0.0, 1.0]] * N, atol=1e-6)
    for _ in range(25):
        obs, _, _, _ = env.step(torch.zeros(N, 10))
    np.testing.assert_allclose(obs["critic"][:, 14:16].numpy(), [[1.0, 0.0]] * N, atol=1e-5)  # t = 0.25 s


def _phis(base_z, g, q):
    ori = math.exp(-(g[0] ** 2 + g[1] ** 2) / SIG)
    h = math.exp(-(((base_z - 0.62) / 0.6565) ** 2) / SIG)
    j = (math.exp(-q[0] ** 2 / SIG) + math.exp(-q[5] ** 2 / SIG) + math.exp(-((q[1] - q[6]) ** 2) / SIG)
         + math.exp(-((q[2] + q[7]) ** 2) / SIG)) / 4
    return np.array([ori, h, j])


PB = [REWARD_TERMS.index(t) for t in ("ori_pb", "base_height_pb", "joint_reg_pb")]


def test_pbrs_terms_by_hand_with_masks(env):
    env.reset()
    theta = 0.4
    jq = env.joint_q
    jq[:, 2] = 0.72
    jq[:, 3:7] = torch.tensor(axis_angle_quat([1, 0, 0], theta), dtype=torch.float32)
    q = np.array([0.1, 0.3, -0.2, 0.4, 0.0, -0.2, 0.1, -0.2, 0.4, 0.0])
    jq[:, 7:] = torch.tensor(q, dtype=torch.float32)
    env.refresh()
    prev = np.array([[0.5, 0.6, 0.7]] * N, np.float32)
    wp.to_torch(env.pb_prev)[:] = torch.from_numpy(prev)
    wp.to_torch(env.pb_valid)[:] = torch.tensor([1, 0], dtype=torch.int32)  # env 1: just reset
    wp.to_torch(env.dones).zero_()
    env._compute_rewards()
    phi = np.array([math.exp(-math.sin(theta) ** 2 / SIG), math.exp(-((0.10 / 0.6565) ** 2) / SIG),
                    (math.exp(-0.01 / SIG) + math.exp(-0.04 / SIG) + math.exp(-0.04 / SIG)
                     + math.exp(-0.16 / SIG)) / 4])
    np.testing.assert_allclose(phi, _phis(0.72, [0, math.sin(theta)], q), rtol=1e-12)
    got = wp.to_torch(env.term_values).numpy()[:, PB]
    # weight 1 x dt x (phi' - phi) / dt = phi' - phi
    np.testing.assert_allclose(got[0], phi - prev[0], rtol=1e-4, atol=1e-6)
    assert (got[1] == 0.0).all()
    np.testing.assert_allclose(wp.to_torch(env.pb_prev).numpy(), np.tile(phi, (N, 1)), rtol=1e-5)
    assert wp.to_torch(env.pb_valid).tolist() == [1, 1]
    # a done step is masked too (the reference's ~reset_buf)
    wp.to_torch(env.dones)[:] = torch.tensor([1.0, 0.0])
    env._compute_rewards()
    got = wp.to_torch(env.term_values).numpy()[:, PB]
    assert (got[0] == 0.0).all() and np.abs(got[1]).max() < 1e-6  # env 1: same state, phi' = phi


def test_pbrs_terms_on_real_transitions_and_reset_mask(env):
    env.reset()
    zeros = torch.zeros(N, 10)
    env.step(zeros)
    assert (wp.to_torch(env.term_values).numpy()[:, PB] == 0).all(), "first step after reset is masked"

    def phis():
        g = wp.to_torch(env.proj_gravity).numpy()
        z = env.base_pos_t[:, 2].numpy()
        q = env.joint_q[:, 7:].numpy()
        return np.stack([_phis(float(z[e]), g[e], q[e].astype(float)) for e in range(N)])

    before = phis()
    env.step(zeros)
    after = phis()
    got = wp.to_torch(env.term_values).numpy()[:, PB]
    np.testing.assert_allclose(got, after - before, rtol=1e-3, atol=1e-6)
    assert np.abs(got).max() > 0
    # env 1 times out: its done step and the step after its reset are masked, env 0 is not
    env.episode_length_buf[1] = env.max_episode_length
    _, _, done, _ = env.step(zeros)
    assert done.tolist() == [0.0, 1.0]
    got = wp.to_torch(env.term_values).numpy()[:, PB]
    assert (got[1] == 0).all() and np.abs(got[0]).max() > 0
    env.step(zeros)
    got = wp.to_torch(env.term_values).numpy()[:, PB]
    assert (got[1] == 0).all() and np.abs(got[0]).max() > 0


def test_normalized_lin_vel_tracking(env):
    env.reset()
    env.joint_qd[:, 0:3] = torch.tensor([1.0, 0.2, 0.0])
    env.refresh()
    env.commands_t[:, :3] = torch.tensor([3.0, -0.5, 0.0])
    env._compute_rewards()
    t = REWARD_TERMS.index("tracking_lin_vel")
    err = (2.0 / 4.0) ** 2 + (0.7 / 1.5) ** 2
    expect = 10.0 * env.dt * math.exp(-err / 0.5)
    np.testing.assert_allclose(wp.to_torch(env.term_values).numpy()[:, t], expect, rtol=1e-4)


def _terminated_after(env, quat=None, z=0.69, v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    env.reset()
    jq = env.joint_q
    jq[:, 2] = z
    if quat is not None:
        jq[:, 3:7] = torch.tensor(quat, dtype=torch.float32)
    env.joint_qd[:, 0:3] = torch.tensor(v)
    env.joint_qd[:, 3:6] = torch.tensor(w)
    env.refresh()
    wp.to_torch(env.contact_sensor.total_force).zero_()  # no contact termination
    env._check_terminations()
    return wp.to_torch(env.terminated).tolist(), env.reset_buf.tolist()


@pytest.mark.parametrize("state, fires", [
    ({}, False),
    ({"v": (8.0, 6.5, 0.0)}, True),  # |v| = 10.3
    ({"v": (8.0, 5.5, 0.0)}, False),  # |v| = 9.7
    ({"w": (3.0, 0.0, 4.5)}, True),  # |w| = 5.4
    ({"w": (3.0, 0.0, 3.5)}, False),
    ({"quat": axis_angle_quat([0, 1, 0], math.asin(0.75))}, True),  # |g_x| = 0.75
    ({"quat": axis_angle_quat([1, 0, 0], math.asin(0.75))}, True),  # |g_y| = 0.75
    ({"quat": axis_angle_quat([1, 1, 0], math.asin(0.9))}, False),  # |g_x| = |g_y| = 0.64
    ({"z": 0.28}, True),
    ({"z": 0.32}, False),
])
def test_termination_rules(env, state, fires):
    term, done = _terminated_after(env, **state)
    assert term == [int(fires)] * N and done == [float(fires)] * N


def test_rules_off_by_default_and_standing_robot_survives():
    e = tasks.make("humanoid", num_envs=N, device="cpu", **STILL, **{
        "termination.max_lin_vel": None, "termination.max_ang_vel": None,
        "termination.max_tilt": None, "termination.min_base_height": None})
    term, _ = _terminated_after(e, v=(20.0, 0.0, 0.0), w=(9.0, 0.0, 0.0), z=0.2,
                                quat=axis_angle_quat([0, 1, 0], 1.2))
    assert term == [0] * N
    # the task's rules on: a robot standing 1 s with zero actions never terminates
    env = tasks.make("humanoid", num_envs=N, device="cpu", **STILL)
    env.reset()
    for _ in range(100):
        _, _, done, _ = env.step(torch.zeros(N, 10))
        assert not done.any()
    g = wp.to_torch(env.proj_gravity)
    assert (g[:, :2].abs() < 0.7).all() and (env.base_pos_t[:, 2] > 0.3).all()


@pytest.mark.parametrize("task", [t for t in tasks.list() if t != "humanoid"])
def test_other_tasks_keep_legged_gym_setup(task):
    c = tasks.get_cfg(task)
    assert c.observations.layout == "legged_gym"
    assert c.rewards.ori_pb == c.rewards.base_height_pb == c.rewards.joint_reg_pb == 0.0
    assert not c.rewards.tracking_lin_vel_normalized
    t = c.termination
    assert t.max_lin_vel is None and t.max_ang_vel is None and t.max_tilt is None and t.min_base_height is None


def test_bad_layout_is_rejected():
    with pytest.raises(ValueError, match="observations.layout"):
        tasks.get_cfg("humanoid", **{"observations.layout": "pbrs"})
