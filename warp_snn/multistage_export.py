"""Export-friendly MultiStagePopSAN: plain tensor ops only, no auxiliary heads.

`MultiStagePopSANInference(model)` copies a trained `MultiStagePopSAN` and computes the same
deterministic final action in a form TorchScript can script and ONNX can trace. The auxiliary
heads are training-only and are not copied.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from .multistage import MultiStagePopSAN


class _Stage(nn.Module):
    """One stage: optional temporal shrink of its input, then its LIF layers at the stage's T."""

    def __init__(self, synapses: nn.ModuleList, shrink_weight: torch.Tensor | None, current_decay: float,
                 voltage_decay: float, threshold: float):
        super().__init__()
        self.synapses = copy.deepcopy(synapses).requires_grad_(False)
        self.shrinks = shrink_weight is not None
        self.register_buffer("shrink_weight", shrink_weight.detach().clone() if shrink_weight is not None
                             else torch.zeros(0, 0))
        self.current_decay, self.voltage_decay, self.threshold = current_decay, voltage_decay, threshold

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.shrinks:
            pop_mean = x.mean(dim=2).t()  # (B, T_in)
            alpha = torch.softmax(self.shrink_weight.unsqueeze(0) * pop_mean.unsqueeze(1), dim=2)
            x = torch.einsum("but,tbn->ubn", alpha, x)
        for synapse in self.synapses:
            current_in = synapse(x)  # (T, B, N_out): nn.Linear acts on the last dimension
            c = torch.zeros_like(current_in[0])
            v = torch.zeros_like(c)
            s = torch.zeros_like(c)
            out: list[torch.Tensor] = []
            for t in range(current_in.shape[0]):
                c = self.current_decay * c + current_in[t]
                v = self.voltage_decay * v * (1.0 - s) + c
                s = (v > self.threshold).to(x.dtype)
                out.append(s)
            x = torch.stack(out)
        return x


class MultiStagePopSANInference(nn.Module):
    def __init__(self, model: MultiStagePopSAN):
        super().__init__()
        if model.encoding != "deterministic":
            raise ValueError("MultiStagePopSANInference exports the deterministic encoder only")
        self.encoder_mean = nn.Parameter(model.encoder_mean.detach().clone(), requires_grad=False)
        self.encoder_std = nn.Parameter(model.encoder_std.detach().clone(), requires_grad=False)
        self.encoder_threshold = float(model.encoder_params.threshold)
        self.timesteps = int(model.stage_timesteps[0])
        lif = model.lif
        stages = []
        for stage, n_layers in enumerate(model.stage_layers):
            first = model.first_synapse_of_stage(stage)
            last = first + n_layers + (1 if stage == model.n_stages - 1 else 0)
            weight = model.shrink_weights[stage - 1] if stage > 0 else None
            stages.append(_Stage(model.synapses[first:last], weight, float(lif.current_decay),
                                 float(lif.voltage_decay), float(lif.threshold)))
        self.stages = nn.ModuleList(stages)
        self.decoder_weight = nn.Parameter(model.decoder_weight.detach().clone(), requires_grad=False)
        self.decoder_bias = nn.Parameter(model.decoder_bias.detach().clone(), requires_grad=False)
        self.act_dim, self.pop_dim = model.act_dim, model.pop_dim
        self.decoder_tanh = bool(model.decoder_tanh)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        z = (obs.unsqueeze(-1) - self.encoder_mean) / self.encoder_std
        stimulation = torch.exp(-0.5 * z * z).flatten(1)
        v = torch.zeros_like(stimulation)
        spikes: list[torch.Tensor] = []
        for _ in range(self.timesteps):
            v = v + stimulation
            s = (v > self.encoder_threshold).to(obs.dtype)
            v = v - s * self.encoder_threshold
            spikes.append(s)
        x = torch.stack(spikes)
        for stage in self.stages:
            x = stage(x)
        rates = x.mean(dim=0).view(obs.shape[0], self.act_dim, self.pop_dim)
        action = (rates * self.decoder_weight).sum(dim=-1) + self.decoder_bias
        if self.decoder_tanh:
            action = torch.tanh(action)
        return action
