"""tasks/symmetry.py: the left-right mirror of observations and actions, checked against the robots themselves
(CPU): the mirrored joint configuration puts every body at its partner's mirror image, and the mirrored state
gives the mirrored observation row."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import warp as wp
from tool_loader import SMALL_A1_FLAT, SMALL_POPSAN, cpu_trainer, load_tool

import newton
import tasks
from tasks.env import LocomotionEnv
from tasks.symmetry import ObservationMirror, augment, mirror_name
from warp_snn.rsl_rl_actor import READOUT_RATES, READOUT_RATES_MIRRORED

REFLECT = np.diag([1.0, -1.0, 1.0])
# one env each, no noise; Cassie on a plane (its scan then reads 0 everywhere, mirrored or not)
TASKS = {"a1_flat": {}, "anymal_c_flat": {}, "humanoid": {}, "cassie": {"terrain.mesh_type": "plane"}}


@pytest.fixture(scope="module", params=sorted(TASKS))
def env(request):
    cfg = tasks.get_cfg(request.param, num_envs=1, **{"noise.add_noise": False, **TASKS[request.param]})
    env = LocomotionEnv(cfg, device="cpu")
    yield env
    env.close()


def _quat_matrix(q):  # xyzw
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _mirror_quat(q):  # R Rot R for the reflection y -> -y, in xyzw
    x, y, z, w = q
    return np.array([-x, y, -z, w])


def _set_state(env, base_pos, base_quat, base_vel, angles, rates):
    info = env.robot
    q = env.state.joint_q.numpy()
    qd = env.state.joint_qd.numpy()
    q[0:3], q[3:7], qd[0:6] = base_pos, base_quat, base_vel
    q[info.q_index], qd[info.qd_index] = angles, rates
    env.state.joint_q.assign(q)
    env.state.joint_qd.assign(qd)


def _random_state(env, rng):
    info = env.robot
    quat = rng.normal(size=4) * np.array([0.15, 0.15, 0.6, 0]) + np.array([0, 0, 0, 1.0])
    quat /= np.linalg.norm(quat)
    angles = info.default_dof_pos + rng.uniform(-0.3, 0.3, info.num_actions)
    return (np.array([0.3, 0.4, 2.0]), quat, rng.normal(size=6), angles, rng.normal(size=info.num_actions))


def _mirror_state(env, state):
    mirror = ObservationMirror(env)
    perm, sign = mirror.action_perm.numpy(), mirror.action_sign.numpy()
    pos, quat, vel, angles, rates = state
    vel_m = np.concatenate([vel[:3] * [1, -1, 1], vel[3:] * [-1, 1, -1]])  # linear (world), angular (world)
    return pos * [1, -1, 1], _mirror_quat(quat), vel_m, sign * angles[perm], sign * rates[perm]


def test_the_mirror_is_an_involution(env):
    mirror = ObservationMirror(env)
    torch.manual_seed(0)
    for group, width in (("policy", env.num_obs), ("critic", env.num_privileged_obs)):
        x = torch.rand(5, width) * 2 - 1
        torch.testing.assert_close(mirror.row(group, mirror.row(group, x)), x)
    a = torch.randn(5, env.num_actions)
    torch.testing.assert_close(mirror.actions(mirror.actions(a)), a)
    assert not torch.equal(mirror.actions(a), a)


def test_the_default_pose_is_its_own_mirror_image(env):
    mirror = ObservationMirror(env)
    default = torch.as_tensor(env.robot.default_dof_pos, dtype=torch.float32)
    torch.testing.assert_close(mirror.actions(default), default)


def test_the_mirrored_joint_configuration_mirrors_every_body(env):
    """Forward kinematics: with the base at the origin, body b's partner in the mirrored configuration sits at
    b's mirror image, turned by b's orientation conjugated with the reflection (catches a wrong flip list)."""
    info, rng = env.robot, np.random.default_rng(1)
    names = info.body_names
    partner = [names.index(mirror_name(n)) for n in names]
    poses = []
    state = (np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(6),
             info.default_dof_pos + rng.uniform(-0.4, 0.4, info.num_actions), np.zeros(info.num_actions))
    for s in (state, _mirror_state(env, state)):
        _set_state(env, *s)
        newton.eval_fk(env.model, env.state.joint_q, env.state.joint_qd, env.state)
        poses.append(env.state.body_q.numpy()[: info.bodies_per_env].copy())
    (orig, mirrored), moved = poses, 0
    for b in range(len(names)):
        np.testing.assert_allclose(mirrored[partner[b], :3], REFLECT @ orig[b, :3], atol=1e-5, err_msg=names[b])
        expect = REFLECT @ _quat_matrix(orig[b, 3:]) @ REFLECT
        np.testing.assert_allclose(_quat_matrix(mirrored[partner[b], 3:]), expect, atol=1e-5, err_msg=names[b])
        moved += partner[b] != b
    assert moved >= 2 * info.num_actions // 3  # the legs' bodies have partners on the other side


def test_the_mirrored_state_gives_the_mirrored_observations(env):
    """The env's own observation kernel on a random state and on its mirror image (the last actions and the
    commands mirrored too, the humanoid's gait clock half a period on) against ObservationMirror's rows."""
    rng = np.random.default_rng(2)
    state = _random_state(env, rng)
    actions = torch.randn(1, env.num_actions) * 0.3
    commands = torch.tensor([[0.6, -0.3, 0.4]])
    mirror = ObservationMirror(env)
    rows = []
    half_period = int(round(0.5 * env.cfg.observations.gait_period / env.dt))
    for s, a, c, shift in ((state, actions, commands, 0),
                           (_mirror_state(env, state), mirror.actions(actions), commands * torch.tensor([1, -1, -1]),
                            half_period)):
        _set_state(env, *s)
        wp.to_torch(env.actions).copy_(a)
        env.commands_t[:, :3] = c
        length = wp.to_torch(env.episode_length)
        length.fill_(7 + shift)
        obs = env.refresh()
        rows.append({k: obs[k].clone() for k in ("policy", "critic")})
    for group in ("policy", "critic"):
        torch.testing.assert_close(rows[1][group], mirror.row(group, rows[0][group]), atol=1e-4, rtol=1e-4)
    assert not torch.allclose(rows[1]["policy"], rows[0]["policy"])


def test_the_mirrored_motion_is_the_motion_mirrored(env):
    """Dynamics, not only kinematics: from a state in the air (no contacts) and its mirror image, five env steps
    of random actions and of the same actions mirrored give mirrored joint trajectories. Catches a one-sided
    model (a mass, inertia, joint axis, limit, armature or gain that differs between the sides), which would
    make its policies turn one way more easily than the other. Our MJCF models (Cassie, the humanoid) mirror
    exactly; the published URDFs' bases do not quite (A1's trunk centre of mass sits 4.1 mm left of its middle,
    ANYmal-C's 2 mm right, with products of inertia to match), which moves their joints by < 1e-3 rad in these
    five steps, where a wrong flip moves them by ~0.6 rad."""
    tolerance = {"cassie": 1e-6, "humanoid": 1e-6}.get(env.cfg.name, 3e-3)
    rng = np.random.default_rng(3)
    info, mirror = env.robot, ObservationMirror(env)
    perm, sign = mirror.action_perm.numpy(), mirror.action_sign.numpy()
    quat = np.array([0.05, -0.08, 0.3, 1.0])
    quat /= np.linalg.norm(quat)
    state = (np.array([0.3, 0.4, 2.0]), quat, rng.normal(size=6) * 0.2,
             info.default_dof_pos + rng.uniform(-0.3, 0.3, info.num_actions), rng.normal(size=info.num_actions) * 0.5)
    actions = [torch.randn(1, env.num_actions, generator=torch.Generator().manual_seed(k)) * 0.5 for k in range(5)]
    runs = []
    for s, acts in ((state, actions), (_mirror_state(env, state), [mirror.actions(a) for a in actions])):
        env.reset()
        _set_state(env, *s)
        env.refresh()
        angles, rates = [], []
        for a in acts:
            _, _, dones, _ = env.step(a)
            assert not dones.any()  # a reset would end the trajectory
            angles.append(env.state.joint_q.numpy()[info.q_index].copy())
            rates.append(env.state.joint_qd.numpy()[info.qd_index].copy())
        runs.append((np.array(angles), np.array(rates)))
    (angles, rates), (angles_m, rates_m) = runs
    assert np.abs(angles - angles[:1]).max() > 0.01  # it moved
    np.testing.assert_allclose(angles_m, sign * angles[:, perm], atol=tolerance)
    np.testing.assert_allclose(rates_m, sign * rates[:, perm], atol=tolerance / env.dt)


def test_augment_appends_the_mirror_images(env):
    obs = env.get_observations()
    doubled, actions = augment(env, obs=obs.clone(), actions=None)
    assert actions is None and doubled.batch_size[0] == 2 * obs.batch_size[0]
    torch.testing.assert_close(doubled["policy"][1:], ObservationMirror(env).row("policy", obs["policy"]))


@pytest.mark.parametrize("actor", [["actor=mlp"], ["actor=popsan", "timesteps=3"]])
def test_ppo_trains_on_the_mirrored_minibatches_too(actor, capsys):
    trainer, _ = cpu_trainer([*SMALL_A1_FLAT, *actor, "policy.actor_hidden_dims=[32,16]",
                              "symmetry.augmentation=true", "symmetry.mirror_loss_coef=0.5", "max_iterations=1"])
    assert trainer.alg.symmetry is not None and trainer.alg.symmetry.use_data_augmentation
    seen = []
    critic_forward = trainer.alg.critic.forward

    def counted(obs, *args, **kwargs):
        seen.append(obs.batch_size[0])
        return critic_forward(obs, *args, **kwargs)

    trainer.alg.critic.forward = counted
    update, losses = trainer.alg.update, []
    trainer.alg.update = lambda: losses.append(update()) or losses[-1]
    trainer.learn()
    steps = trainer.rsl_cfg["num_steps_per_env"] * trainer.env.num_envs
    assert 2 * steps // trainer.alg.num_mini_batches in seen  # each minibatch and its mirror image
    assert losses[0]["symmetry"] > 0  # the mirror loss of a policy not yet symmetric


def test_the_readout_cache_serves_the_mirrored_samples_too():
    """A readout-only PopSAN with symmetry: the rollout records the rates of each step's mirror image too, and
    two iterations end where the run that re-runs the frozen layers on every (mirrored) minibatch ends."""
    base = [*SMALL_POPSAN, "policy.frozen=[encoder,synapses]", "symmetry.augmentation=true",
            "symmetry.mirror_loss_coef=0.5", "max_iterations=2"]
    runs = []
    for extra in ([], ["policy.readout_cache=false"]):
        trainer, _ = cpu_trainer([*base, *extra])
        trainer.learn()
        runs.append(trainer)
    cached, plain = runs
    assert cached.readout_cache and not plain.readout_cache
    stored = cached.alg.storage.observations
    assert not torch.equal(stored[READOUT_RATES], stored[READOUT_RATES_MIRRORED])
    for module in ("actor", "critic"):
        for (name, a), (_, b) in zip(getattr(cached.alg, module).named_parameters(),
                                     getattr(plain.alg, module).named_parameters()):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=name)
    assert not torch.equal(cached.alg.actor.popsan.decoder_weight, cpu_trainer(base)[0].alg.actor.popsan.decoder_weight)


@pytest.mark.parametrize("extra, message", [
    (["actor=mlp", "symmetry.mirror_loss_coef=-1"], "symmetry.mirror_loss_coef must be finite and >= 0"),
    (["actor=mlp", "ppo.graph_update=true"], "does not combine with ppo.graph_update"),
    (["actor=popsan", "teacher=checkpoints/a1_flat_popsan_cpu_kickstart_150.pt", "symmetry.mirror_loss_coef=0.5"],
     "symmetry.mirror_loss_coef is PPO's; a distillation (teacher=) takes symmetry.augmentation=true"),
])
def test_symmetry_refuses_what_it_cannot_mirror(extra, message, capsys):
    argv = [*SMALL_A1_FLAT, "symmetry.augmentation=true", *extra, "max_iterations=1", "log_root=/tmp/never_written"]
    assert load_tool("train").main(argv) == 2
    assert message in capsys.readouterr().err


def test_the_scan_mirror_takes_each_point_to_its_reflection():
    from tasks.symmetry import scan_mirror
    from warp_terrain.sampling import DEFAULT_X_POINTS, DEFAULT_Y_POINTS

    for xs, ys in ((DEFAULT_X_POINTS, DEFAULT_Y_POINTS), ([round(-0.5 + 0.1 * i, 1) for i in range(11)],) * 2):
        gx, gy = np.meshgrid(np.asarray(xs, np.float32), np.asarray(ys, np.float32), indexing="ij")
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)  # the HeightScanner's order
        perm = scan_mirror(pts)
        np.testing.assert_allclose(pts[perm], pts * [1, -1], atol=1e-6)
        assert (perm != np.arange(len(pts))).sum() > len(pts) // 2
    with pytest.raises(ValueError, match="not symmetric in y"):
        scan_mirror(np.array([[0.0, 0.1], [0.0, 0.2]]))
