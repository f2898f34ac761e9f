"""Export-friendly PopSAN: plain tensor ops only (no autograd Functions, no Warp).

`PopSANInference(model)` copies a trained `PopSAN` and computes the same deterministic forward in a
form that TorchScript can script and ONNX can trace (the T loop unrolls), for deployment.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from .popsan import PopSAN


class PopSANInference(nn.Module):
    def __init__(self, model: PopSAN):
        super().__init__()
        if model.encoding != "deterministic":
            raise ValueError("PopSANInference exports the deterministic encoder only")
        self.encoder_mean = nn.Parameter(model.encoder_mean.detach().clone(), requires_grad=False)
        self.encoder_std = nn.Parameter(model.encoder_std.detach().clone(), requires_grad=False)
        self.synapses = copy.deepcopy(model.synapses).requires_grad_(False)
        with torch.no_grad():  # the weights the module computes with (rounded to TF32 with weight_tf32)
            for synapse, weight in zip(self.synapses, model.synapse_weights()):
                synapse.weight.copy_(weight)
        self.decoder_weight = nn.Parameter(model.decoder_weight.detach().clone(), requires_grad=False)
        self.decoder_bias = nn.Parameter(model.decoder_bias.detach().clone(), requires_grad=False)
        self.timesteps = int(model.timesteps)
        self.act_dim, self.pop_dim = model.act_dim, model.pop_dim
        self.encoder_threshold = float(model.encoder_params.threshold)
        self.current_decay = float(model.lif.current_decay)
        self.voltage_decay = float(model.lif.voltage_decay)
        self.threshold = float(model.lif.threshold)
        self.decoder_tanh = bool(model.decoder_tanh)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        z = (obs.unsqueeze(-1) - self.encoder_mean) / self.encoder_std
        stimulation = torch.exp(-0.5 * z * z).flatten(1)
        enc_v = torch.zeros_like(stimulation)
        currents: list[torch.Tensor] = []
        volts: list[torch.Tensor] = []
        spikes: list[torch.Tensor] = []
        out_sum = torch.zeros(obs.shape[0], self.act_dim * self.pop_dim, device=obs.device, dtype=obs.dtype)
        for _ in range(self.timesteps):
            enc_v = enc_v + stimulation
            x = (enc_v > self.encoder_threshold).to(obs.dtype)
            enc_v = enc_v - x * self.encoder_threshold
            for index, synapse in enumerate(self.synapses):
                current_in = synapse(x)
                if len(currents) <= index:
                    currents.append(torch.zeros_like(current_in))
                    volts.append(torch.zeros_like(current_in))
                    spikes.append(torch.zeros_like(current_in))
                currents[index] = self.current_decay * currents[index] + current_in
                volts[index] = self.voltage_decay * volts[index] * (1.0 - spikes[index]) + currents[index]
                spikes[index] = (volts[index] > self.threshold).to(obs.dtype)
                x = spikes[index]
            out_sum = out_sum + x
        rates = (out_sum / self.timesteps).view(obs.shape[0], self.act_dim, self.pop_dim)
        action = (rates * self.decoder_weight).sum(dim=-1) + self.decoder_bias
        if self.decoder_tanh:
            action = torch.tanh(action)
        return action
