"""warp_snn.ppo_loop: rsl-rl's PPO loop with a replaceable policy loss, and its KL penalty (ppo.kl_coef)."""

from __future__ import annotations

import copy

import pytest
import torch
from rsl_rl.algorithms import PPO
from ppo_helpers import fill_rollout, paired_updates
from tensordict import TensorDict

from tasks.train_cfg import TrainCfg
from tasks.trainer import SURROGATE_PPO, rsl_rl_config
from tasks.policy_shift import policy_shift
from warp_snn.ppo_loop import DeviceRate, capturable_sampling, fused_adam_twin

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


def _build(alg_class: str, actor: dict = MLP_ACTOR, device: str = "cpu", **alg_kw):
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
    return PPO.construct_algorithm(_obs(torch.Generator().manual_seed(0)).to(device), TinyEnv(), cfg, device)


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
    ours = _build(SURROGATE_PPO, schedule=schedule, kl_coef=0.0)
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
    penalised = _build(SURROGATE_PPO, kl_coef=2.0, **kw)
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
        alg = _build(SURROGATE_PPO, actor=POPSAN_ACTOR, kl_coef=coef, schedule="fixed", learning_rate=1e-2,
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


@pytest.mark.parametrize("kl_coef", [0.0, 0.5])
def test_the_sync_free_update_takes_rsl_rls_steps_and_rates_exactly(kl_coef):
    """The adaptive rate decided on the device (DeviceRate) moves as rsl-rl's host-side rule does, and on the
    CPU every Adam step is the same: identical weights, losses and final rate after two updates. The rate of
    3e-3 against desired_kl 1e-3 moves."""
    plain = _build(SURROGATE_PPO, kl_coef=kl_coef, desired_kl=1e-3)
    ours = _build(SURROGATE_PPO, kl_coef=kl_coef, desired_kl=1e-3, sync_free_update=True)
    assert ours.device_rate is not None and plain.device_rate is None
    rates = []
    for seed in (1, 2):
        losses_plain, losses_ours = paired_updates(plain, ours, lambda alg: _rollout(alg, seed), seed=seed + 4)
        assert losses_ours == losses_plain
        assert ours.learning_rate == plain.learning_rate
        rates.append(plain.learning_rate)
        for p, q in zip([*plain.actor.parameters(), *plain.critic.parameters()],
                        [*ours.actor.parameters(), *ours.critic.parameters()]):
            assert torch.equal(p, q)
    assert rates[0] != 3e-3  # the rule moved the rate (both directions: the next test)
    assert all(isinstance(g["lr"], float) for g in ours.optimizer.param_groups)  # floats again for checkpoints


@pytest.mark.parametrize("schedule", ["adaptive", "fixed"])
def test_the_graphed_update_takes_the_plain_updates_steps_exactly(schedule):
    """ppo.graph_update: the first update eager, then every step on the minibatch copied into the tensors a
    CUDA graph replays (on the CPU run eagerly through those tensors): the same steps as rsl-rl's loop."""
    plain = _build("PPO", desired_kl=1e-3, schedule=schedule)  # rsl-rl's own
    ours = _build(SURROGATE_PPO, desired_kl=1e-3, schedule=schedule, graph_update=True)
    assert ours.graph_step is not None and ours.device_rate is not None
    for seed in (1, 2, 3):
        losses_plain, losses_ours = paired_updates(plain, ours, lambda alg: _rollout(alg, seed), seed=seed + 4)
        assert losses_ours == losses_plain
        assert ours.learning_rate == plain.learning_rate
        for p, q in zip([*plain.actor.parameters(), *plain.critic.parameters()],
                        [*ours.actor.parameters(), *ours.critic.parameters()]):
            assert torch.equal(p, q)
    assert ours.graph_step.static is not None  # the last two updates went through the copied minibatch


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("graph_update", [False, True])
def test_on_cuda_the_sync_free_and_graphed_updates_step_as_rsl_rls(graph_update):
    """On the GPU: fused Adam reading the rate from a device tensor, and (graph_update) the step captured at the
    second update and replayed: the same rates, and weights within fused Adam's rounding of the plain loop's."""
    plain = _build("PPO", device="cuda", desired_kl=1e-3)  # rsl-rl's own
    ours = _build(SURROGATE_PPO, device="cuda", desired_kl=1e-3, sync_free_update=True, graph_update=graph_update)
    assert ours.optimizer.param_groups[0]["fused"]
    for seed in (1, 2, 3):
        losses_plain, losses_ours = paired_updates(
            plain, ours, lambda alg: fill_rollout(alg, _obs, NUM_ENVS, STEPS, seed, 3.0, device="cuda"), seed=seed + 4)
        assert losses_ours == pytest.approx(losses_plain, rel=1e-4, abs=1e-6)
        assert ours.learning_rate == pytest.approx(plain.learning_rate, rel=1e-6)
        for p, q in zip([*plain.actor.parameters(), *plain.critic.parameters()],
                        [*ours.actor.parameters(), *ours.critic.parameters()]):
            torch.testing.assert_close(q, p, rtol=1e-4, atol=1e-5)
    if graph_update:
        assert ours.graph_step.graph is not None  # captured, and replayed for the last two updates
    else:
        assert ours.graph_step is None


def test_capturable_sampling_draws_the_same_actions_without_torch_normal(monkeypatch):
    """The update forward's discarded sample: `torch.normal(mean, std)` reads `std.min()` back to the host,
    which a CUDA graph capture refuses (H100, 2026-12-22); inside the context the same numbers come from
    `rsample`, and the distribution's own `sample` is back afterwards."""
    alg = _build(SURROGATE_PPO, device="cpu")
    distribution = alg.actor.distribution
    mean = torch.randn(64, 3)  # the tiny actor acts in 3 dimensions
    distribution.update(mean)
    torch.manual_seed(5)
    expected = distribution.sample()
    real_normal = torch.normal

    def refuse(*args, **kwargs):
        raise AssertionError("torch.normal called")

    monkeypatch.setattr(torch, "normal", refuse)
    with capturable_sampling(distribution):
        torch.manual_seed(5)
        drawn = distribution.sample()
    assert torch.equal(drawn, expected) and not drawn.requires_grad
    monkeypatch.setattr(torch, "normal", real_normal)
    assert "sample" not in vars(distribution)
    torch.manual_seed(5)
    assert torch.equal(distribution.sample(), expected)


def test_the_device_rate_follows_rsl_rls_rule_at_its_bounds():
    param = torch.nn.Parameter(torch.zeros(2))
    opt = torch.optim.Adam([param], lr=1.0)
    for float32_groups in (False, True):
        rate = DeviceRate(opt, "cpu", float32_groups=float32_groups)
        for start, kl, expect in [(1.2e-5, 1.0, 1e-5), (8e-3, 0.0001, 1e-2), (1e-3, 0.02, 1e-3 / 1.5),
                                  (1e-3, 0.001, 1e-3 * 1.5), (1e-3, 0.0, 1e-3), (1e-3, 0.005, 1e-3)]:
            rate.begin(start)
            assert opt.param_groups[0]["lr"] is rate.group_rate
            rate.adapt(torch.tensor(kl), desired_kl=0.005)
            assert float(rate.rate) == expect
            assert float(rate.group_rate) == pytest.approx(expect, rel=1e-7)
            assert rate.end() == expect and opt.param_groups[0]["lr"] == expect


def test_the_fused_twin_steps_as_adam_and_stays_fused_after_loading_a_checkpoint():
    """CUDA's sync-free update steps a fused Adam reading a tensor rate; here on the CPU (fused Adam runs there
    too): it steps as the unfused Adam does, and loading an unfused optimizer's state (a checkpoint of a run
    without the option) keeps it fused, with its step counts where fused Adam wants them."""
    torch.manual_seed(0)
    weights = [torch.randn(5, 3), torch.randn(3)]
    plain_params = [torch.nn.Parameter(w.clone()) for w in weights]
    plain = torch.optim.Adam(plain_params, lr=1e-2)
    twin_params = [torch.nn.Parameter(w.clone()) for w in weights]
    twin = fused_adam_twin(torch.optim.Adam(twin_params, lr=1e-2))
    assert twin.param_groups[0]["fused"] and twin.param_groups[0]["params"] == twin_params
    rate = DeviceRate(twin, "cpu", float32_groups=True)

    def step(opt, params, lr):
        for p in params:
            p.grad = torch.sin(p.detach() * 3.0) + 0.1
        opt.step()

    for i in range(3):
        rate.begin(1e-2 / (i + 1))
        step(twin, twin_params, None)
        rate.end()
        plain.param_groups[0]["lr"] = 1e-2 / (i + 1)
        step(plain, plain_params, None)
    for p, q in zip(plain_params, twin_params):
        torch.testing.assert_close(q, p, rtol=1e-5, atol=1e-6)
    twin.load_state_dict(copy.deepcopy(plain.state_dict()))  # unfused: fused=False, foreach=None in its group
    group = twin.param_groups[0]
    assert group["fused"] and not group["foreach"]
    assert all(twin.state[p]["step"].dtype == torch.float32 for p in twin_params)
    rate.begin(5e-3)
    step(twin, twin_params, None)
    plain.param_groups[0]["lr"] = 5e-3
    step(plain, plain_params, None)
    for p, q in zip(plain_params, twin_params):
        torch.testing.assert_close(q, p, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="needs Adam or AdamW"):
        fused_adam_twin(torch.optim.SGD(plain_params, lr=0.1))


def test_training_config_selects_our_loop_with_its_options():
    train = TrainCfg()
    cfg = rsl_rl_config(train)  # rsl-rl's steps exactly (the first test), the losses read once per update
    assert cfg["algorithm"]["class_name"] == SURROGATE_PPO and cfg["algorithm"]["kl_coef"] == 0.0
    assert not cfg["algorithm"]["sync_free_update"] and not cfg["algorithm"]["graph_update"]
    train.ppo.kl_coef, train.ppo.sync_free_update = 1.5, True
    cfg = rsl_rl_config(train)
    assert cfg["algorithm"]["kl_coef"] == 1.5 and cfg["algorithm"]["sync_free_update"]
    train.stages = 2  # the multi-stage network's AuxiliaryPPO takes the penalty too
    cfg = rsl_rl_config(train)
    assert cfg["algorithm"]["class_name"] == "warp_snn.aux_ppo:AuxiliaryPPO" and cfg["algorithm"]["kl_coef"] == 1.5


def test_a_negative_or_non_finite_coefficient_is_refused():
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="kl_coef must be finite and >= 0"):
            _build(SURROGATE_PPO, kl_coef=bad)


def test_the_graphed_update_refuses_what_its_copies_would_miss():
    with pytest.raises(ValueError, match="per-minibatch advantage normalisation"):
        _build(SURROGATE_PPO, graph_update=True, normalize_advantage_per_mini_batch=True)
