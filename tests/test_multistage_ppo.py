"""rsl-rl integration of MultiStagePopSAN: the actor model, its export, and AuxiliaryPPO."""

from __future__ import annotations

import copy

import pytest
import torch
from rsl_rl.algorithms import PPO
from ppo_helpers import fill_rollout, paired_updates
from tensordict import TensorDict

from warp_snn.aux_ppo import AuxiliaryPPO, clipped_surrogate, default_aux_weights, validate_aux_weights
from warp_snn.rsl_rl_multistage import MultiStagePopSANActorModel

NUM_ENVS, STEPS, OBS_DIM, ACT_DIM = 6, 4, 5, 2
ACTOR = "warp_snn.rsl_rl_multistage:MultiStagePopSANActorModel"
GAUSSIAN = {"class_name": "GaussianDistribution", "init_std": 1.0}


class TinyEnv:
    """The part of rsl-rl's VecEnv that PPO.construct_algorithm reads."""

    num_envs = NUM_ENVS
    num_actions = ACT_DIM


def _obs(generator) -> TensorDict:
    return TensorDict({"policy": torch.randn(NUM_ENVS, OBS_DIM, generator=generator) * 2}, batch_size=[NUM_ENVS])


def _cfg(alg_class: str, **alg_kw) -> dict:
    return {
        "algorithm": {"class_name": alg_class, "num_learning_epochs": 2, "num_mini_batches": 2,
                      "learning_rate": 1e-3, **alg_kw},
        "actor": {"class_name": ACTOR, "hidden_dims": [12, 10, 8], "stage_timesteps": [3, 2, 1], "pop_dim": 4,
                  "distribution_cfg": GAUSSIAN},
        "critic": {"class_name": "MLPModel", "hidden_dims": [16], "activation": "elu"},
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "num_steps_per_env": STEPS,
        "multi_gpu": None,
    }


def _randomise(actor: MultiStagePopSANActorModel) -> None:
    with torch.no_grad():
        for synapse in [*actor.popsan.synapses, *actor.popsan.aux_synapses]:
            synapse.weight.normal_(0.0, 2.5 / synapse.weight.shape[1] ** 0.5)
            synapse.bias.uniform_(-0.2, 0.6)


def _build(alg_class: str, seed: int = 0, **alg_kw):
    torch.manual_seed(seed)
    alg = PPO.construct_algorithm(_obs(torch.Generator().manual_seed(0)), TinyEnv(), _cfg(alg_class, **alg_kw), "cpu")
    _randomise(alg.actor)
    return alg


def _rollout(alg, seed: int = 1) -> None:
    fill_rollout(alg, _obs, NUM_ENVS, STEPS, seed)


def test_final_only_weights_reproduce_plain_ppo():
    plain = _build("PPO")
    aux = _build("warp_snn.aux_ppo:AuxiliaryPPO", aux_weights=[0.0, 0.0, 1.0])
    losses_plain, losses_aux = paired_updates(plain, aux, _rollout)
    for key in ("value", "surrogate", "entropy"):
        assert losses_aux[key] == losses_plain[key], key
    assert losses_aux["surrogate_head2"] == losses_plain["surrogate"]
    for (name, p), q in zip(plain.actor.named_parameters(), aux.actor.parameters()):
        assert torch.equal(p, q), name
    assert aux.learning_rate == plain.learning_rate


def test_weighted_update_matches_hand_computed_losses_and_trains_the_heads():
    alg = _build("warp_snn.aux_ppo:AuxiliaryPPO", aux_weights=[0.2, 0.3, 0.5], num_learning_epochs=1,
                 num_mini_batches=1, schedule="fixed")
    assert alg.aux_weights == (0.2, 0.3, 0.5)
    _rollout(alg)
    st = alg.storage
    obs = st.observations.flatten(0, 1)
    actions, old_lp, adv = st.actions.flatten(0, 1), st.actions_log_prob.flatten(0, 1), st.advantages.flatten(0, 1)
    with torch.no_grad():
        mean_only = alg.actor(obs)
    alg.actor(obs, stochastic_output=True)  # training mode + autograd: every head runs
    means = alg.actor.head_means
    assert len(means) == 3
    torch.testing.assert_close(means[-1], mean_only)
    std = alg.actor.distribution.std
    expected = [clipped_surrogate(torch.distributions.Normal(m, std).log_prob(actions).sum(-1), old_lp, adv,
                                  alg.clip_param).item() for m in means]
    heads_before = [p.detach().clone() for p in alg.actor.popsan.aux_synapses.parameters()]
    losses = alg.update()
    for i, e in enumerate(expected):
        assert losses[f"surrogate_head{i}"] == pytest.approx(e, rel=1e-5, abs=1e-6)
    assert losses["surrogate"] == pytest.approx(0.2 * expected[0] + 0.3 * expected[1] + 0.5 * expected[2],
                                                rel=1e-5, abs=1e-6)
    for before, after in zip(heads_before, alg.actor.popsan.aux_synapses.parameters()):
        assert not torch.equal(before, after)


def test_rollout_skips_heads_and_export_matches_final_head():
    alg = _build("warp_snn.aux_ppo:AuxiliaryPPO")
    assert alg.aux_weights == (0.2, 0.3, 0.5)
    actor = alg.actor
    obs = _obs(torch.Generator().manual_seed(9))
    with torch.inference_mode():
        action = actor(obs)
    assert len(actor.head_means) == 1
    jit = torch.jit.script(actor.as_jit())
    torch.testing.assert_close(jit(obs["policy"]), action, rtol=0, atol=1e-6)
    onnx_model = actor.as_onnx(verbose=False)
    torch.testing.assert_close(onnx_model(*[obs["policy"]]), action, rtol=0, atol=1e-6)
    with pytest.raises(RuntimeError, match="skipped the auxiliary heads"):
        actor.aux_log_probs(torch.zeros(NUM_ENVS, ACT_DIM))


def test_aux_weight_validation():
    assert default_aux_weights(2) == (0.3, 0.7)
    assert sum(default_aux_weights(5)) == pytest.approx(1.0)
    assert default_aux_weights(5)[-1] == max(default_aux_weights(5))
    with pytest.raises(ValueError, match="one weight per head"):
        validate_aux_weights((0.5, 0.5), 3)
    with pytest.raises(ValueError, match="sum to 1"):
        validate_aux_weights((0.2, 0.2, 0.2), 3)
    with pytest.raises(ValueError, match=">= 0"):
        validate_aux_weights((-0.5, 0.5, 1.0), 3)
    with pytest.raises(ValueError, match="one weight per head"):
        _build("warp_snn.aux_ppo:AuxiliaryPPO", aux_weights=[0.5, 0.5])


def test_actor_rejects_state_dependent_std():
    obs = _obs(torch.Generator().manual_seed(0))
    with pytest.raises(ValueError, match="GaussianDistribution"):
        MultiStagePopSANActorModel(obs, {"actor": ["policy"]}, "actor", ACT_DIM, hidden_dims=(8, 8),
                                   stage_timesteps=(2, 1),
                                   distribution_cfg={"class_name": "HeteroscedasticGaussianDistribution"})


def test_aux_ppo_needs_a_multi_head_actor():
    plain = _build("PPO")
    with pytest.raises(TypeError, match="auxiliary heads"):
        from rsl_rl.models import MLPModel

        obs = _obs(torch.Generator().manual_seed(0))
        mlp = MLPModel(obs, {"actor": ["policy"]}, "actor", ACT_DIM, distribution_cfg=copy.deepcopy(GAUSSIAN))
        AuxiliaryPPO(mlp, plain.critic, plain.storage)
