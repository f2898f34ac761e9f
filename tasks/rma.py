"""Rapid Motor Adaptation (Kumar et al. 2021), the set-up of the paper's A1 (its `A1-RMA` code).

Phase 1, `rma.phase=base`: an MLP encoder mu maps the env factors e (friction, added base mass, the per-joint
motor strengths; the env's `env_factors` group) to a latent z, 18 wide as in the paper's code; the actor
(PopSAN or MLP) acts on [o, z], and PPO trains actor and encoder end to end. The env factors are privileged:
a robot cannot measure them.
Phase 2, `rma.phase=adapt rma.base=<phase-1 run>`: an adaptation module phi estimates z from the last H
proprioceptive policy rows (the env's `history` group); the frozen base policy acts on [o, phi(history)], as
deployed, and phi regresses onto mu(e) on the states that policy visits (on-policy, as in RMA). A phase-2
checkpoint is an ordinary one: play.py, the exports and energy.py run its adapted actor.
"""

from __future__ import annotations

import copy

import torch
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP
from tensordict import TensorDict
from torch import nn

from warp_snn.rsl_rl_actor import ExportedSpikingActor, PopSANActorModel

LATENT_GROUP = "rma_latent"  # stands for z while the base model sizes its network: [o, z]
SOURCES = ("env_factors", "history")  # phase 1 reads e through mu, phase 2 the history through phi
# RMA's temporal convolutions (kernel, stride) over a 50-step history; shorter histories keep the leading ones
# that still fit
CONV_SPEC = ((8, 4), (5, 1), (5, 1))


class EnvFactorEncoder(nn.Module):
    """mu: env factors (N, F) -> latent (N, latent_dim), an ELU MLP."""

    def __init__(self, num_factors: int, latent_dim: int, hidden_dims) -> None:
        super().__init__()
        self.num_factors = int(num_factors)
        self.net = MLP(num_factors, latent_dim, list(hidden_dims), "elu")

    def forward(self, factors: torch.Tensor) -> torch.Tensor:
        return self.net(factors)


class AdaptationModule(nn.Module):
    """phi: history (N, H x D), oldest row first -> latent (N, latent_dim): a per-step linear embedding (ELU),
    1-D convolutions over time (`CONV_SPEC`, ELU) and a linear head."""

    def __init__(self, width: int, history_length: int, latent_dim: int, channels: int = 32) -> None:
        super().__init__()
        if history_length < 1:
            raise ValueError(f"the adaptation module needs a history of >= 1 step, got {history_length}")
        self.width, self.history_length = int(width), int(history_length)
        self.embed = nn.Sequential(nn.Linear(width, channels), nn.ELU())
        layers, length = [], history_length
        for kernel, stride in CONV_SPEC:
            if length < kernel:
                break
            layers += [nn.Conv1d(channels, channels, kernel, stride=stride), nn.ELU()]
            length = (length - kernel) // stride + 1
        self.convs = nn.Sequential(*layers)
        self.head = nn.Linear(channels * length, latent_dim)

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        x = self.embed(history.reshape(history.shape[0], self.history_length, self.width))
        x = self.convs(x.transpose(1, 2))
        return self.head(x.flatten(1))


def _with_latent_group(obs: TensorDict, obs_groups: dict, obs_set: str, latent_dim: int) -> tuple:
    """`obs` and `obs_groups` with a zero LATENT_GROUP appended to `obs_set`, so that the base model sizes its
    network (and normaliser) for [o, z]."""
    obs = obs.clone(recurse=False)
    obs[LATENT_GROUP] = torch.zeros(obs.batch_size[0], latent_dim, device=obs.device)
    return obs, {**obs_groups, obs_set: [*obs_groups[obs_set], LATENT_GROUP]}


class _RMAActor:
    """What the two RMA actors add to their base model: mu, phi (phase 2) and the latent in `get_latent`."""

    def _setup_rma(self, obs: TensorDict, latent_source: str, latent_dim: int, encoder_hidden_dims,
                   history_length: int) -> None:
        if latent_source not in SOURCES:
            raise ValueError(f"latent_source must be one of {SOURCES}, got {latent_source!r}")
        for group in ("env_factors", latent_source):
            if group not in obs.keys():
                raise ValueError(f"the RMA actor needs the env's {group!r} observation group (tasks/rma.py)")
        self.latent_source = latent_source
        self.policy_groups = [g for g in self.obs_groups if g != LATENT_GROUP]
        self.policy_dim = self.obs_dim - latent_dim
        self.env_encoder = EnvFactorEncoder(obs["env_factors"].shape[-1], latent_dim, encoder_hidden_dims)
        self.adaptation = None
        if latent_source == "history":
            flat = obs["history"].shape[-1]
            if history_length < 1 or flat % history_length:
                raise ValueError(f"history group of width {flat} is not history_length={history_length} rows")
            self.adaptation = AdaptationModule(flat // history_length, history_length, latent_dim)
        self.extra_dim = obs[latent_source].shape[-1]

    def rma_latent(self, obs: TensorDict) -> torch.Tensor:
        if self.latent_source == "history":
            return self.adaptation(obs["history"])
        return self.env_encoder(obs["env_factors"])

    def _policy_rows(self, obs: TensorDict) -> list[torch.Tensor]:
        return [obs[g] for g in self.policy_groups]

    def _actor_input(self, obs: TensorDict) -> torch.Tensor:
        return torch.cat([*self._policy_rows(obs), self.rma_latent(obs)], dim=-1)

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        return self.obs_normalizer(self._actor_input(obs))

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization:
            with torch.no_grad():
                self.obs_normalizer.update(self._actor_input(obs))

    def flat_input(self, obs: TensorDict) -> torch.Tensor:
        """One row per env, what the exported actor takes: [policy row, env factors (phase 1) or history]."""
        return torch.cat([*self._policy_rows(obs), obs[self.latent_source]], dim=-1)

    def tensordict_from_flat(self, x: torch.Tensor) -> TensorDict:
        """The inverse of `flat_input` (an actor of one policy group, as every task's)."""
        (group,) = self.policy_groups
        return TensorDict({group: x[:, : self.policy_dim], self.latent_source: x[:, self.policy_dim :]},
                          batch_size=[x.shape[0]])


class RMAMLPActorModel(_RMAActor, MLPModel):
    """rsl-rl's MLPModel on [o, z] (the paper's ANN baseline of A1-RMA)."""

    def __init__(self, obs: TensorDict, obs_groups: dict, obs_set: str, output_dim: int,
                 latent_source: str = "env_factors", latent_dim: int = 18, encoder_hidden_dims=(256, 128),
                 history_length: int = 50, **kwargs) -> None:
        MLPModel.__init__(self, *_with_latent_group(obs, obs_groups, obs_set, latent_dim), obs_set, output_dim,
                          **kwargs)
        self._setup_rma(obs, latent_source, latent_dim, encoder_hidden_dims, history_length)

    def as_jit(self) -> nn.Module:
        return ExportedRMAActor(self, copy.deepcopy(self.mlp))

    def as_onnx(self, verbose: bool) -> nn.Module:
        return ExportedRMAActor(self, copy.deepcopy(self.mlp))


class RMAPopSANActorModel(_RMAActor, PopSANActorModel):
    """The PopSAN actor on [o, z]: the paper's spiking A1-RMA policy (its encoder and phi stay ANN, as there)."""

    def __init__(self, obs: TensorDict, obs_groups: dict, obs_set: str, output_dim: int,
                 latent_source: str = "env_factors", latent_dim: int = 18, encoder_hidden_dims=(256, 128),
                 history_length: int = 50, **kwargs) -> None:
        PopSANActorModel.__init__(self, *_with_latent_group(obs, obs_groups, obs_set, latent_dim), obs_set,
                                  output_dim, **kwargs)
        self._setup_rma(obs, latent_source, latent_dim, encoder_hidden_dims, history_length)

    def as_jit(self) -> nn.Module:
        from warp_snn.export import PopSANInference  # noqa: PLC0415

        return ExportedRMAActor(self, PopSANInference(self.popsan))

    def as_onnx(self, verbose: bool) -> nn.Module:
        return self.as_jit()


class ExportedRMAActor(ExportedSpikingActor):
    """[policy row, env factors or history] -> deterministic actions, for rsl-rl-style TorchScript / ONNX export:
    the latent from mu (phase 1) or phi (phase 2), the normaliser, then the network (`policy`)."""

    def __init__(self, model: _RMAActor, net: nn.Module) -> None:
        super().__init__(model, net)
        self.policy_dim = int(model.policy_dim)
        self.input_size = int(model.policy_dim + model.extra_dim)
        source = model.adaptation if model.latent_source == "history" else model.env_encoder
        self.latent = copy.deepcopy(source)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        obs, extra = x[:, : self.policy_dim], x[:, self.policy_dim :]
        return self.policy(self.obs_normalizer(torch.cat([obs, self.latent(extra)], dim=-1)))


class RMAAdaptation:
    """Phase 2 as an rsl-rl-style algorithm for the trainer's loop: the base policy acts (deterministic) on
    [o, phi(history)], each rollout's histories and env factors are kept, and `update` regresses phi onto
    mu(e) (MSE, Adam) over them; every other weight stays frozen. The base run's critic rides along in the
    checkpoints, so `init=` can fine-tune the adapted actor with PPO."""

    def __init__(self, actor: _RMAActor, critic_state_dict: dict, num_envs: int, num_steps: int,
                 learning_rate: float, num_learning_epochs: int, num_mini_batches: int, device,
                 max_grad_norm: float = 1.0) -> None:
        if actor.adaptation is None:
            raise ValueError("RMAAdaptation needs an actor with latent_source='history'")
        self.actor, self.critic_state_dict, self.device = actor, critic_state_dict, device
        for name, p in actor.named_parameters():
            p.requires_grad_(name.startswith("adaptation."))
        self.optimizer = torch.optim.Adam(actor.adaptation.parameters(), lr=learning_rate)
        self.learning_rate = learning_rate
        self.epochs, self.mini_batches, self.max_grad_norm = num_learning_epochs, num_mini_batches, max_grad_norm
        history = actor.adaptation.history_length * actor.adaptation.width
        self.histories = torch.zeros(num_steps, num_envs, history, device=device)
        self.factors = torch.zeros(num_steps, num_envs, actor.env_encoder.num_factors, device=device)
        self.step = 0

    def act(self, obs: TensorDict) -> torch.Tensor:
        self.histories[self.step].copy_(obs["history"])
        self.factors[self.step].copy_(obs["env_factors"])
        return self.actor(obs).detach()

    def process_env_step(self, obs, rewards, dones, extras) -> None:
        self.step += 1

    def compute_returns(self, obs) -> None:
        pass

    def update(self) -> dict[str, float]:
        histories, factors = self.histories[: self.step].flatten(0, 1), self.factors[: self.step].flatten(0, 1)
        self.step = 0
        with torch.no_grad():
            targets = self.actor.env_encoder(factors)
            # how much of the latent's variance phi explains on this rollout, before it trains on it (1 = all)
            explained = 1.0 - (self.actor.adaptation(histories) - targets).pow(2).mean() / targets.var(dim=0).mean(
            ).clamp_min(1e-12)
        total, count = torch.zeros((), device=self.device), 0
        size = max(1, histories.shape[0] // self.mini_batches)
        for _ in range(self.epochs):
            order = torch.randperm(histories.shape[0], device=self.device)
            for k in range(self.mini_batches):
                idx = order[k * size : (k + 1) * size]
                loss = torch.nn.functional.mse_loss(self.actor.adaptation(histories[idx]), targets[idx])
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if self.max_grad_norm:
                    nn.utils.clip_grad_norm_(self.actor.adaptation.parameters(), self.max_grad_norm)
                self.optimizer.step()
                total += loss.detach()
                count += 1
        return {"adaptation": float(total / max(count, 1)), "adaptation_r2": float(explained)}

    def train_mode(self) -> None:
        self.actor.train()

    def eval_mode(self) -> None:
        self.actor.eval()

    def get_policy(self) -> _RMAActor:
        return self.actor

    def save(self) -> dict:
        return {"actor_state_dict": self.actor.state_dict(), "critic_state_dict": self.critic_state_dict,
                "optimizer_state_dict": self.optimizer.state_dict()}

    def load(self, payload: dict, load_cfg=None, strict: bool = True) -> bool:
        self.actor.load_state_dict(payload["actor_state_dict"], strict=strict)
        self.critic_state_dict = payload["critic_state_dict"]
        if "optimizer_state_dict" in payload:
            self.optimizer.load_state_dict(payload["optimizer_state_dict"])
        return True


def load_base_weights(actor: _RMAActor, base_actor_state: dict) -> None:
    """A phase-1 actor's weights into a phase-2 actor: everything but phi, which starts fresh."""
    missing, unexpected = actor.load_state_dict(base_actor_state, strict=False)
    fresh = [k for k in missing if not k.startswith("adaptation.")]
    if fresh or unexpected:
        raise ValueError(f"the base checkpoint's actor does not fit (missing {fresh[:3]}, unexpected "
                         f"{list(unexpected)[:3]}): was it an rma.phase=base run with these sizes?")



def build_adaptation(obs: TensorDict, env, rsl_cfg: dict, train, device, resuming: bool) -> RMAAdaptation:
    """Phase 2's algorithm: the phase-2 actor with the base run's weights (unless `resuming`, when the
    trainer loads the checkpoint's), beside the base run's critic."""
    from rsl_rl.utils import resolve_class  # noqa: PLC0415

    from . import checkpoint  # noqa: PLC0415

    actor_class, actor_cfg = resolve_class(rsl_cfg["actor"])
    actor = actor_class(obs, rsl_cfg["obs_groups"], "actor", env.num_actions, **actor_cfg).to(device)
    critic: dict = {}
    if not resuming:
        _, base = checkpoint.load_resume(train.rma.base)
        load_base_weights(actor, base["actor_state_dict"])
        critic = base["critic_state_dict"]
    r = train.rma
    return RMAAdaptation(actor, critic, env.num_envs, rsl_cfg["num_steps_per_env"], r.learning_rate,
                         r.num_learning_epochs, r.num_mini_batches, device)
