"""RMA (tasks/rma.py): env factors, motor strength, the history group, both phases end to end, CPU."""

from __future__ import annotations

import os

import pytest
import torch
import warp as wp
from tensordict import TensorDict
from tool_loader import load_checkpoint as _load
from tool_loader import cpu_trainer, load_tool
from tool_loader import train_run as _run

SMALL = ["task=a1_flat", "num_envs=8", "device=cpu", "ppo.num_steps_per_env=4", "save_interval=1",
         "policy.critic_hidden_dims=[32,16]", "policy.actor_hidden_dims=[32,16]", "rma.encoder_hidden_dims=[16]",
         "rma.latent_dim=4", "rma.history_length=10"]


@pytest.fixture(scope="module")
def base_dir(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("rma_base"), "base",
                [*SMALL, "actor=popsan", "timesteps=3", "rma.phase=base", "max_iterations=2"])


@pytest.fixture(scope="module")
def adapt_dir(tmp_path_factory, base_dir):
    return _run(tmp_path_factory.mktemp("rma_adapt"), "adapt",
                ["num_envs=8", "device=cpu", "save_interval=1", "rma.phase=adapt", f"rma.base={base_dir}",
                 "rma.history_length=10", "max_iterations=2"])


def _env(overrides: list[str]):
    from tasks.cli import parse_train_args
    from tasks.env import LocomotionEnv

    train, task = parse_train_args(["task=a1_flat", "num_envs=4", "device=cpu", *overrides])
    return train, task, LocomotionEnv(task, device="cpu")


def test_motor_strength_scales_the_pd_torques():
    one_pd_step = ["domain_rand.push_robots=false", "sim.decimation=1"]
    _, _, env = _env(one_pd_step)
    _, _, weak = _env([*one_pd_step, "domain_rand.randomize_motor_strength=true",
                       "domain_rand.motor_strength_range=[0.5,0.5]"])
    actions = torch.full((4, env.num_actions), 0.3)
    env.step(actions)
    weak.step(actions)
    # one PD step from the same reset state (same seed): the torques differ by the factor alone
    full, half = wp.to_torch(env.torques), wp.to_torch(weak.torques)
    assert full.abs().max() > 0.1
    assert torch.allclose(half, 0.5 * full, atol=1e-5)
    assert torch.equal(weak.env_factors_t[:, 2:], torch.full((4, env.num_actions), 0.5))


def test_env_factors_and_history_groups():
    train, task, env = _env(["rma.phase=base", "rma.history_length=3"])  # phase base: no history
    obs = env.get_observations()
    assert "history" not in obs.keys()
    factors = obs["env_factors"]
    assert factors.shape == (4, 2 + env.num_actions)
    assert task.domain_rand.randomize_base_mass and task.domain_rand.randomize_motor_strength  # RMA's defaults
    assert torch.equal(factors[:, 0], wp.to_torch(env.friction))
    assert torch.equal(factors[:, 1], wp.to_torch(env.added_mass))

    _, task, env = _env(["observations.history_length=3", "domain_rand.push_robots=false"])
    width = env.history_width
    assert width == env.num_obs  # a1_flat has no height scan
    rows = [env.get_observations()["policy"].clone()]
    hist = env.get_observations()["history"].view(4, 3, width)
    assert torch.equal(hist, rows[0][:, None].expand(4, 3, width))  # after reset: filled with the first row
    for _ in range(4):
        obs, _, dones, _ = env.step(torch.zeros(4, env.num_actions))
        rows.append(obs["policy"].clone())
        assert not dones.any()
    hist = obs["history"].view(4, 3, width)
    assert torch.equal(hist, torch.stack(rows[-3:], dim=1))  # oldest first, the current row last
    env.done_mask.fill_(True)  # an env reset this step starts its history afresh
    env._compute_observations()
    obs = env.get_observations()
    assert torch.equal(obs["history"].view(4, 3, width), obs["policy"][:, None].expand(4, 3, width))


def test_adaptation_module_sizes_and_gradients():
    from tasks.rma import AdaptationModule

    for length in (1, 6, 10, 50):
        phi = AdaptationModule(7, length, 5)
        x = torch.randn(3, length * 7, requires_grad=True)
        out = phi(x)
        assert out.shape == (3, 5)
        out.sum().backward()
        assert x.grad.abs().sum() > 0
    # the row order matters: the convolutions see time
    phi = AdaptationModule(4, 10, 3)
    x = torch.randn(2, 10, 4)
    assert not torch.allclose(phi(x.reshape(2, -1)), phi(x.flip(1).reshape(2, -1)))


@pytest.mark.parametrize("actor", ["mlp", "popsan"])
def test_rma_actor_reads_the_latent_and_trains_its_encoder(actor):
    from tasks.rma import RMAMLPActorModel, RMAPopSANActorModel

    n, obs_dim, nf = 6, 9, 5
    obs = TensorDict({"policy": torch.randn(n, obs_dim), "env_factors": torch.randn(n, nf)}, batch_size=[n])
    cls = RMAMLPActorModel if actor == "mlp" else RMAPopSANActorModel
    extra = {"backend": "torch", "timesteps": 3} if actor == "popsan" else {}
    model = cls(obs, {"actor": ["policy"]}, "actor", 3, latent_dim=4, encoder_hidden_dims=[8], hidden_dims=[16],
                distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0}, **extra)
    assert model.obs_dim == obs_dim + 4 and model.policy_dim == obs_dim
    out = model(obs)
    changed = obs.clone()
    changed["env_factors"] = obs["env_factors"] + 3.0
    assert not torch.allclose(model(changed), out)  # the env factors reach the actions through z
    out.pow(2).sum().backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.env_encoder.parameters())
    flat = model.flat_input(obs)
    assert flat.shape == (n, obs_dim + nf)
    assert torch.allclose(model(model.tensordict_from_flat(flat)), model(obs))


def test_a_base_run_then_an_adaptation_run(base_dir, adapt_dir):
    base = _load(os.path.join(base_dir, "model_2.pt"))
    assert base["config"]["task"]["observations"]["env_factors"]
    assert any(k.startswith("env_encoder.") for k in base["actor_state_dict"])
    adapted = _load(os.path.join(adapt_dir, "model_2.pt"))
    cfg = adapted["config"]
    assert cfg["train"]["rma"]["phase"] == "adapt" and cfg["train"]["actor"] == "popsan"
    assert cfg["train"]["timesteps"] == 3 and cfg["train"]["rma"]["latent_dim"] == 4  # taken from the base run
    assert cfg["task"]["observations"]["history_length"] == 10
    state = adapted["actor_state_dict"]
    for key, value in base["actor_state_dict"].items():  # the base policy and mu stay frozen
        assert torch.equal(state[key], value), key
    assert any(k.startswith("adaptation.") for k in state)
    for key, value in base["critic_state_dict"].items():  # the base run's critic rides along
        assert torch.equal(adapted["critic_state_dict"][key], value)


def test_adaptation_learns_the_latent(base_dir, tmp_path):
    trainer, env = cpu_trainer(["num_envs=8", "device=cpu", "rma.phase=adapt", f"rma.base={base_dir}",
                                "rma.history_length=10", "rma.learning_rate=3e-3", "rma.num_learning_epochs=5",
                                "ppo.num_steps_per_env=8", "max_iterations=6"])
    actor = trainer.alg.actor

    def gap() -> float:
        obs = env.get_observations()
        with torch.no_grad():
            return float((actor.adaptation(obs["history"]) - actor.env_encoder(obs["env_factors"])).pow(2).mean())

    before = gap()
    trainer.learn()
    assert gap() < 0.5 * before


def test_adaptation_resumes_and_plays(adapt_dir, tmp_path, capsys):
    assert load_tool("train").main([f"resume={adapt_dir}", "max_iterations=3"]) == 0
    payload = _load(os.path.join(adapt_dir, "model_3.pt"))
    assert payload["iter"] == 3 and "optimizer_state_dict" in payload
    out = tmp_path / "export"
    assert load_tool("play").main([f"checkpoint={adapt_dir}", "num_envs=2", "steps=5", "device=cpu",
                                   f"export={out}"]) == 0
    lines = capsys.readouterr().out.splitlines()
    diffs = {line.split(":")[0]: float(line.split(":")[1]) for line in lines if "max_diff" in line}
    assert diffs["torchscript_max_diff"] < 1e-5 and diffs["onnx_max_diff"] < 1e-5  # the exports act as phi + policy
    from tasks.policy_export import onnx_metadata

    from tasks.energy_report import measure

    row = measure(adapt_dir, num_envs=2, steps=3, device="cpu")  # energy.py: the spiking network of the actor
    assert row["actor"] == "SNN" and row["final_T"] == 3 and row["synaptic_ops"] > 0
    meta = onnx_metadata(str(out / "policy.onnx"))
    assert meta["rma"]["history_length"] == 10
    assert meta["input_dim"] == meta["obs_dim"] * 11  # the policy row and ten rows of history


def test_a_base_run_exports_with_its_env_factors(base_dir, tmp_path, capsys):
    out = tmp_path / "export"
    assert load_tool("play").main([f"checkpoint={base_dir}", "num_envs=2", "steps=3", "device=cpu",
                                   f"export={out}"]) == 0
    lines = capsys.readouterr().out.splitlines()
    diffs = {line.split(":")[0]: float(line.split(":")[1]) for line in lines if "max_diff" in line}
    assert diffs["torchscript_max_diff"] < 1e-5 and diffs["onnx_max_diff"] < 1e-5
    from tasks.policy_export import onnx_metadata

    meta = onnx_metadata(str(out / "policy.onnx"))
    assert meta["input_dim"] == meta["obs_dim"] + len(meta["rma"]["env_factors"]) == meta["obs_dim"] + 14


@pytest.mark.parametrize("extra, message", [
    (["rma.phase=fast"], "rma.phase must be one of"),
    (["rma.phase=adapt"], "needs rma.base="),
    (["rma.phase=adapt", "rma.base=/nonexistent/run"], "does not exist"),
    (["rma.phase=adapt", "rma.base={base}", "actor=mlp"], "drop 'actor'"),
    (["rma.phase=adapt", "rma.base={base}", "task=a1_flat", "timesteps=5"], "drop 'timesteps'"),
    (["rma.phase=adapt", "rma.base={adapt}"], "is not an rma.phase=base run"),
    (["rma.phase=base", "stages=2"], "single-stage"),
])
def test_rma_errors(base_dir, adapt_dir, extra, message, capsys):
    extra = [e.format(base=base_dir, adapt=adapt_dir) for e in extra]
    assert load_tool("train").main(["num_envs=8", "device=cpu", *extra, "max_iterations=1",
                                    "log_root=/tmp/never_written"]) == 2
    assert message in capsys.readouterr().err
