"""warp_snn.ppo_loop: rsl-rl's PPO loop with a replaceable policy loss, and its KL penalty (ppo.kl_coef)."""

from __future__ import annotations

import copy

import pytest
import torch
from rsl_rl.algorithms import PPO
from ppo_helpers import fill_rollout, paired_updates
from tensordict import TensorDict

from tasks.train_cfg import TrainCfg
from tasks.trainer import KL_PENALTY_PPO, rsl_rl_config
from tasks.policy_shift import policy_shift

NUM_ENVS, STEPS, OBS_DIM, ACT_DIM = 8, 6, 5, 3
GAUSSIAN = {"class_name": "GaussianDistribution", "init_std": 0.5}
MLP_ACTOR = {"class_name": "MLPModel", "hidden_dims": [16, 16], "activation": "elu", "distribution_cfg": GAUSSIAN}
POPSAN_ACTOR = {"class_name": "warp_snn.rsl_rl_actor:PopSANActorModel", "hidden_dims": [16, 12], "pop_dim": 4,
                "timesteps": 5, "distribution_cfg": GAUSSIAN}


class TinyEnv:
    """The part of rsl-rl's VecEnv that PPO.construct_algorithm reads."""

    num_envs = NUM_ENVS
    num_actions = ACT_DIM


def _obs(generator) -> TensorDict:
    return TensorDict({"policy": torch.randn(NUM_ENVS, OBS_DIM, generator=generator) * 2}, batch_size=[NUM_ENVS])


def _build(alg_class: str, actor: dict = MLP_ACTOR, **alg_kw):
    cfg = {
        "algorithm": {"class_name": alg_class, "num_learning_epochs": 2, "num_mini_batches": 2,
                      "learning_rate": 3e-3, **alg_kw},
        "actor": actor,
        "critic": {"class_name": "MLPModel", "hidden_dims": [16], "activation": "elu"},
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "num_steps_per_env": STEPS,
        "multi_gpu": None,
    }
    torch.manual_seed(0)
    return PPO.construct_algorithm(_obs(torch.Generator().manual_seed(0)), TinyEnv(), cfg, "cpu")


def _same_weights(dst, src) -> None:
    dst.actor.load_state_dict(src.actor.state_dict())
    dst.critic.load_state_dict(src.critic.state_dict())


def _rollout(alg, seed: int = 1) -> None:
    fill_rollout(alg, _obs, NUM_ENVS, STEPS, seed, reward_scale=3.0)


def _realised_kl(alg) -> float:
    """Mean KL(rollout policy || current policy) over the whole rollout (the storage keeps it after update)."""
    st = alg.storage
    kl, _ = policy_shift(alg.actor, st.observations.flatten(0, 1), st.actions.flatten(0, 1),
                         st.actions_log_prob.flatten(0, 1), tuple(p.flatten(0, 1) for p in st.distribution_params))
    return float(kl.mean())


@pytest.mark.parametrize("schedule", ["adaptive", "fixed"])
def test_without_the_penalty_it_is_rsl_rls_ppo_exactly(schedule):
    plain = _build("PPO", schedule=schedule)
    ours = _build(KL_PENALTY_PPO, schedule=schedule, kl_coef=0.0)
    losses_plain, losses_ours = paired_updates(plain, ours, _rollout)
    assert losses_ours == losses_plain  # no kl_penalty key either
    for (name, p), q in zip([*plain.actor.named_parameters(), *plain.critic.named_parameters()],
                            [*ours.actor.parameters(), *ours.critic.parameters()]):
        assert torch.equal(p, q), name
    assert ours.learning_rate == plain.learning_rate


def test_the_penalty_is_the_kl_of_each_minibatch_against_the_rollout_policy():
    """One minibatch, two epochs: the first step sees KL 0 (and no gradient from it: plain PPO's step), the
    second the KL of the once-stepped policy, which a plain one-epoch update reproduces."""
    kw = dict(num_learning_epochs=2, num_mini_batches=1, schedule="fixed")
    penalised = _build(KL_PENALTY_PPO, kl_coef=2.0, **kw)
    once = _build("PPO", **{**kw, "num_learning_epochs": 1})
    _same_weights(once, penalised)
    for alg in (penalised, once):
        _rollout(alg)
    storage_copy = copy.deepcopy(once.storage)
    torch.manual_seed(3)
    once.update()
    once.storage = storage_copy  # update() clears its own; the rollout's data are what the KL is taken against
    kl_after_one_step = _realised_kl(once)
    assert kl_after_one_step > 1e-4
    torch.manual_seed(3)
    losses = penalised.update()
    assert losses["kl_penalty"] == pytest.approx(kl_after_one_step / 2, rel=1e-4)


def test_a_large_penalty_holds_a_spiking_actor_near_its_rollout_policy():
    """The point of the penalty: the PopSAN's realised policy change after a whole update shrinks with it."""
    realised = {}
    reference = None
    for coef in (0.0, 30.0):
        alg = _build(KL_PENALTY_PPO, actor=POPSAN_ACTOR, kl_coef=coef, schedule="fixed", learning_rate=1e-2,
                     num_learning_epochs=4)
        if reference is None:
            reference = alg
        else:
            _same_weights(alg, reference)
        _rollout(alg)
        saved = copy.deepcopy(alg.storage)
        torch.manual_seed(7)
        alg.update()
        alg.storage = saved
        realised[coef] = _realised_kl(alg)
    assert realised[0.0] > 0.01
    assert realised[30.0] < 0.5 * realised[0.0], realised


def test_training_config_selects_the_penalised_ppo_only_when_asked():
    train = TrainCfg()
    cfg = rsl_rl_config(train)
    assert cfg["algorithm"]["class_name"] == "PPO" and "kl_coef" not in cfg["algorithm"]
    train.ppo.kl_coef = 1.5
    cfg = rsl_rl_config(train)
    assert cfg["algorithm"]["class_name"] == KL_PENALTY_PPO and cfg["algorithm"]["kl_coef"] == 1.5
    train.stages = 2  # the multi-stage network's AuxiliaryPPO takes the penalty too
    cfg = rsl_rl_config(train)
    assert cfg["algorithm"]["class_name"] == "warp_snn.aux_ppo:AuxiliaryPPO" and cfg["algorithm"]["kl_coef"] == 1.5


def test_a_negative_or_non_finite_coefficient_is_refused():
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="kl_coef must be finite and >= 0"):
            _build(KL_PENALTY_PPO, kl_coef=bad)
