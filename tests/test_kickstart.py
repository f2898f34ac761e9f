"""kickstart.teacher= (PPO whose policy loss also pulls the actor's mean toward a teacher's actions), CPU."""

from __future__ import annotations

import os

import pytest
import torch
from tool_loader import SMALL_A1_FLAT, SMALL_POPSAN, cpu_trainer, resume_without_teacher, small_mlp_teacher
from tool_loader import load_checkpoint as _load
from tool_loader import train_run as _run

@pytest.fixture(scope="module")
def teacher_dir(tmp_path_factory):
    return small_mlp_teacher(tmp_path_factory.mktemp("ks_teacher"))


@pytest.fixture(scope="module")
def kicked_dir(tmp_path_factory, teacher_dir):
    return _run(tmp_path_factory.mktemp("kicked"), "kicked",
                [*SMALL_POPSAN, f"kickstart.teacher={teacher_dir}", "kickstart.decay_iterations=4", "max_iterations=2"])


def test_the_weight_falls_linearly_to_zero():
    from tasks.train_cfg import KickstartCfg

    k = KickstartCfg(teacher="x", coef=2.0, decay_iterations=4)
    assert [k.weight(i) for i in (0, 1, 2, 4, 9)] == [2.0, 1.5, 1.0, 0.0, 0.0]


@pytest.mark.parametrize("frozen", [[], ["policy.frozen=[encoder,synapses]"]])  # the latter decodes stored rates
def test_the_policy_loss_is_ppos_plus_the_weighted_action_gap(teacher_dir, frozen):
    trainer, env = cpu_trainer([*SMALL_POPSAN, f"kickstart.teacher={teacher_dir}", "max_iterations=1", *frozen])
    assert trainer.readout_cache == bool(frozen)
    alg = trainer.alg
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(alg.storage.num_transitions_per_env):
            obs, rewards, dones, extras = env.step(alg.act(obs))
            alg.process_env_step(obs, rewards, dones, extras)
        alg.compute_returns(obs)
    batch = next(alg.storage.mini_batch_generator(1, 1))
    alg.actor(batch.observations, stochastic_output=True)
    log_prob = alg.actor.get_output_log_prob(batch.actions)
    with torch.no_grad():
        gap = float(((alg.actor.output_distribution_params[0] - alg.teacher(batch.observations)) ** 2).mean())
    assert gap > 0
    losses = {}
    for weight in (0.0, 3.0):
        alg.kickstart_weight = weight
        loss, parts = alg.policy_loss(batch, log_prob)
        losses[weight] = float(loss.detach())
        assert float(parts["kickstart_mse"]) == pytest.approx(gap, rel=1e-5)
    assert losses[3.0] - losses[0.0] == pytest.approx(3.0 * gap, rel=1e-4)
    assert not any(p.requires_grad for p in alg.teacher.parameters())


def test_the_pull_brings_the_actors_mean_to_the_teachers(teacher_dir):
    # a pull of 50 against PPO's own terms (no entropy bonus): the actor's mean goes where the teacher's is
    trainer, env = cpu_trainer([*SMALL_A1_FLAT, "actor=mlp", "policy.actor_hidden_dims=[64,32]",
                                f"kickstart.teacher={teacher_dir}", "kickstart.coef=50",
                                "kickstart.decay_iterations=100", "ppo.entropy_coef=0", "ppo.schedule=fixed",
                                "ppo.learning_rate=3e-3", "max_iterations=5"])
    obs = env.get_observations().clone()

    def gap() -> float:
        with torch.no_grad():
            return float(((trainer.alg.actor(obs) - trainer.alg.teacher(obs)) ** 2).mean())

    before = gap()
    trainer.learn()
    assert gap() < 0.3 * before


def test_a_kickstarted_run_keeps_its_teacher_and_resumes_without_its_file(teacher_dir, kicked_dir, tmp_path):
    teacher = _load(os.path.join(teacher_dir, "model_1.pt"))
    payload = _load(os.path.join(kicked_dir, "model_2.pt"))
    assert payload["config"]["train"]["kickstart"]["teacher"] == teacher_dir
    assert "mlp.encoder_mean" in payload["actor_state_dict"]  # the actor is the PopSAN, as for plain PPO
    for key, value in teacher["actor_state_dict"].items():
        assert torch.equal(payload["kickstart_teacher"]["actor_state_dict"][key], value)
    copy = resume_without_teacher(kicked_dir, teacher_dir, tmp_path, 3)
    after = _load(os.path.join(copy, "model_3.pt"))
    assert after["iter"] == 3 and "kickstart_teacher" in after


@pytest.mark.parametrize("extra, message", [
    (["kickstart.teacher=/no/such/run"], "kickstart.teacher: '/no/such/run' does not exist"),
    (["kickstart.decay_iterations=0"], "decay_iterations >= 1"),
    (["kickstart.coef=-1"], "kickstart.coef must be >= 0"),
    (["teacher={t}"], "does not combine with teacher="),
    (["rma.phase=base"], "does not combine with rma"),
])
def test_bad_kickstart_settings_are_refused(teacher_dir, extra, message):
    from tasks.cli import ConfigError, parse_train_args

    argv = [*SMALL_POPSAN, *[e.format(t=teacher_dir) for e in extra]]
    if not any(a.startswith("kickstart.teacher=") for a in argv):
        argv.append(f"kickstart.teacher={teacher_dir}")
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_train_args(argv)
