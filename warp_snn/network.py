"""The whole PopSAN forward and backward as one autograd Function (the `backend="warp"` fast path).

At 4096 envs the network's time is mostly launch and autograd overhead, not arithmetic, so the
network runs as few launches as the math allows and a single autograd node:
  forward  - encoder kernel; per layer one matrix product of all T x B rows (both TF32 halves in one
             product when split) and one LIF kernel that adds the halves and the bias; the output
             population's also writes firing rates, which one more small kernel decodes into the action;
  backward - the output kernel's reverse scan starts from dL/d(action); per layer the weight and
             input gradients (`spike_linear_grads`), a bias sum and the previous layer's reverse
             scan; the encoder's reverse scan last.
It computes what `warp_snn.functional`'s per-layer ops compute (and what the torch reference loop
computes); tests compare all three.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch

from . import encoder_kernels as ek
from . import network_kernels as nk
from .params import LIFParams
from .synapse import _plain_scope, _TF32Scope, input_grad, spike_linear_grads
from .warp_interop import launch


@dataclass(frozen=True)
class NetworkSpec:
    """What a call needs besides the tensors."""

    timesteps: int
    encoder_threshold: float
    bernoulli_seed: int | None
    lif: LIFParams
    decoder_tanh: bool
    split: bool  # TF32-split products in the forward (CUDA only; the split weights are cached)
    split_backward: bool  # and in the backward, where the split of dL/dc costs launches of its own
    backward_tf32: bool = False  # the backward's products as single TF32 ones instead (CUDA; ~1e-3 relative)
    # the synapses compute with their weights rounded to TF32 (`stacked[l]` = W_hi): one exact TF32 product
    # per layer in the forward on CUDA instead of the split's two, and the same function on the CPU
    weight_tf32: bool = False


def _empty(shape, like: torch.Tensor) -> torch.Tensor:
    return torch.empty(shape, device=like.device, dtype=like.dtype)


class NetworkState(NamedTuple):
    """What a forward leaves for the backward (and returns: `action`, `layers`)."""

    obs: torch.Tensor
    mean: torch.Tensor
    std: torch.Tensor
    stimulation: torch.Tensor
    decoder_weight: torch.Tensor
    rates: torch.Tensor
    action: torch.Tensor
    layers: tuple  # encoder spikes, then every layer's, each (T x B, N)
    voltages: tuple  # every layer's membrane voltages (T x B, N) when stored, else a (1, 1) placeholder
    params: tuple  # W_1, b_1, ..., W_L, b_L
    stacked: tuple  # [W_hi; W_lo] per layer when split, W_hi with weight_tf32, else empty

    def obs_to_action(self) -> tuple:
        """The seven single tensors, obs ... action (the rest are per-layer tuples)."""
        return tuple(self[:7])


def network_forward(obs, mean, std, decoder_weight, decoder_bias, spec: NetworkSpec, stacked, layer_params,
                    store: bool) -> NetworkState:
    """The whole forward on plain tensors (no autograd); `store` keeps the voltages the backward needs."""
    t_steps, p = spec.timesteps, spec.lif
    batch, obs_dim = obs.shape
    pop = mean.shape[1]
    act_dim = decoder_weight.shape[0]
    stimulation = _empty((batch, obs_dim * pop), obs)
    spikes = _empty((t_steps, batch, obs_dim * pop), obs)
    bernoulli = spec.bernoulli_seed is not None
    launch(ek.pop_encode_forward, (batch, obs_dim, pop),
           [obs, mean, std, t_steps, spec.encoder_threshold, int(bernoulli),
            int(spec.bernoulli_seed) if bernoulli else 0, stimulation, spikes], obs.device)
    rows = t_steps * batch
    layers = [spikes.view(rows, -1)]
    voltages = []
    n_layers = len(layer_params) // 2
    none = _empty((1, 1), obs)
    rates = action = None
    for index in range(n_layers):
        weight, bias = layer_params[2 * index], layer_params[2 * index + 1]
        width = weight.shape[0]
        halves = 2 if spec.split and not spec.weight_tf32 else 1
        if spec.weight_tf32:  # spikes x TF32 numbers: exact on TF32 tensor cores
            with _plain_scope(obs.is_cuda):
                currents = layers[-1] @ stacked[index].t()
        elif spec.split:
            with _TF32Scope():
                currents = layers[-1] @ stacked[index].t()
        else:
            currents = layers[-1] @ weight.t()
        out = _empty((rows, width), obs)
        voltage = _empty((rows, width), obs) if store else none
        last = index == n_layers - 1
        if last:
            rates = _empty((batch, width), obs)
        launch(nk.lif_layer_forward, (batch, width),
               [currents, bias, halves, t_steps, p.current_decay,
                p.voltage_decay, p.threshold, int(store), int(last), out, voltage,
                rates if last else none], obs.device)
        if last:
            action = _empty((batch, act_dim), obs)
            launch(nk.decode_rates, (batch, act_dim),
                   [rates, decoder_weight, decoder_bias, int(spec.decoder_tanh),
                    action], obs.device)
        layers.append(out)
        voltages.append(voltage)
    return NetworkState(obs, mean, std, stimulation, decoder_weight, rates, action, tuple(layers), tuple(voltages),
                        tuple(layer_params), tuple(stacked) if spec.split or spec.weight_tf32 else ())


def spiking_grads(needs) -> bool:
    """Whether any input but the decoder's (`needs` as `ctx.needs_input_grad` of `_PopSANNetwork.forward`)
    wants a gradient: only then does the backward run through the LIF layers and the encoder, and the forward
    keep the voltages for it."""
    return any(needs[:3]) or any(needs[7:])


def network_backward(state: NetworkState, grad_action: torch.Tensor, spec: NetworkSpec, needs) -> tuple:
    """Gradients (obs, mean, std, decoder weight, decoder bias, W_1, b_1, ..., W_L, b_L) from dL/d(action);
    `needs[i]` says whether input i of `_PopSANNetwork.forward` wants one (None where not)."""
    obs, mean, std, stimulation, decoder_weight, rates, action = state[:7]
    layers, voltages, params, stacked = state.layers, state.voltages, state.params, state.stacked
    n = len(params) // 2
    p, t_steps = spec.lif, spec.timesteps
    batch, obs_dim = obs.shape
    pop = mean.shape[1]
    act_dim = decoder_weight.shape[0]
    grad_action = grad_action.contiguous()

    g_a = grad_action * (1.0 - action * action) if spec.decoder_tanh else grad_action
    grad_dec_w = torch.einsum("ba,bap->ap", g_a, rates.view(batch, act_dim, -1)) if needs[3] else None
    grad_dec_b = g_a.sum(dim=0) if needs[4] else None
    if not spiking_grads(needs):  # the readout alone (policy.frozen=[encoder,synapses]): no pass through time
        return (None, None, None, grad_dec_w, grad_dec_b, *([None] * len(params)))

    width = params[2 * (n - 1)].shape[0]
    grad_currents = _empty((t_steps * batch, width), obs)
    launch(nk.lif_output_decode_backward, (batch, width),
           [grad_action, action, int(spec.decoder_tanh), decoder_weight,
            voltages[-1], t_steps, p.current_decay, p.voltage_decay, p.threshold,
            p.surrogate_half_width, grad_currents], obs.device)
    need_encoder = any(needs[:3])
    carry = 0.0 if spec.bernoulli_seed is not None else 1.0 - spec.encoder_threshold
    grads_params: list[torch.Tensor | None] = [None] * (2 * n)
    splits = [None] * n
    tf32 = spec.backward_tf32 and obs.is_cuda
    if spec.weight_tf32:  # the weights the forward computed with: W_hi, whose split has no low half
        used = list(stacked)
        if spec.split_backward and not tf32:
            splits = [(w, None) for w in stacked]
    else:
        used = [params[2 * i] for i in range(n)]
        if spec.split and spec.split_backward and not tf32:
            splits = [(s[: s.shape[0] // 2], s[s.shape[0] // 2:]) for s in stacked]
    grad_weighted = none = _empty((1, 1), obs)
    for index in reversed(range(n)):
        weight = used[index]
        grad_w, grad_in = spike_linear_grads(grad_currents, layers[index], weight, splits[index], index > 0, tf32)
        grads_params[2 * index] = grad_w if needs[7 + 2 * index] else None
        grads_params[2 * index + 1] = grad_currents.sum(dim=0) if needs[8 + 2 * index] else None
        if index == 0:
            break
        first_hidden = index == 1 and need_encoder
        grad_currents = _empty(grad_in.shape, obs)
        if first_hidden:
            grad_weighted = _empty((batch, grad_in.shape[1]), obs)
        launch(nk.lif_layer_backward, (batch, grad_in.shape[1]),
               [grad_in, voltages[index - 1], t_steps, p.current_decay, p.voltage_decay,
                p.threshold, p.surrogate_half_width, carry, int(first_hidden), grad_currents,
                grad_weighted if first_hidden else none], obs.device)

    grad_obs = grad_mean = grad_std = None
    if need_encoder and n == 1:  # no hidden layer: the output population feeds on the encoder directly
        weights = [sum(carry**j for j in range(t + 1)) for t in range(t_steps)]
        grad_weighted = torch.einsum("t,tbn->bn", torch.tensor(weights, device=obs.device, dtype=obs.dtype),
                                     grad_currents.view(t_steps, batch, -1))
    if need_encoder:
        # dL/dA = sum_t w_t dL/ds_t = (sum_t w_t dL/dc_t) W_1: the encoder's scan is in the weights w_t,
        # so its kernel runs as one step with no carry on dL/dA
        grad_stimulation = input_grad(grad_weighted, used[0], splits[0], tf32)
        grad_mean_terms = _empty((batch, obs_dim, pop), obs)
        grad_std_terms = torch.empty_like(grad_mean_terms)
        launch(ek.pop_encode_backward, (batch, obs_dim, pop),
               [obs, mean, std, stimulation,
                grad_stimulation.view(1, batch, -1), 1, 0.0, grad_mean_terms,
                grad_std_terms], obs.device)
        grad_obs = -grad_mean_terms.sum(dim=2) if needs[0] else None
        grad_mean = grad_mean_terms.sum(dim=0) if needs[1] else None
        grad_std = grad_std_terms.sum(dim=0) if needs[2] else None
    return (grad_obs, grad_mean, grad_std, grad_dec_w, grad_dec_b, *grads_params)


class _PopSANNetwork(torch.autograd.Function):
    @staticmethod
    def forward(ctx, obs, mean, std, decoder_weight, decoder_bias, spec: NetworkSpec, stacked, *layer_params):
        """`layer_params` = W_1, b_1, ..., W_L, b_L; `stacked[l]` = [W_hi; W_lo] of layer l when split."""
        state = network_forward(obs, mean, std, decoder_weight, decoder_bias, spec, stacked, layer_params,
                                store=spiking_grads(ctx.needs_input_grad))
        ctx.spec = spec
        ctx.n_layers = len(layer_params) // 2
        # the spike outputs never get gradients: without this autograd would hand backward a zero tensor of
        # every layer's (T, B, N) spikes (gigabytes of memset per PPO minibatch on rough terrain)
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(*state.obs_to_action(), *state.layers, *state.voltages, *state.params,
                              *state.stacked)
        outputs = [l.view(spec.timesteps, obs.shape[0], -1) for l in state.layers]
        ctx.mark_non_differentiable(*outputs)
        return (state.action, *outputs)

    @staticmethod
    def backward(ctx, grad_action, *_grad_spikes):
        spec, n = ctx.spec, ctx.n_layers
        if grad_action is None:  # the action was not used by the loss
            return (None,) * (7 + 2 * n)
        saved = ctx.saved_tensors
        state = NetworkState(*saved[:7], saved[7:8 + n], saved[8 + n:8 + 2 * n], saved[8 + 2 * n:8 + 4 * n],
                             saved[8 + 4 * n:])
        grads = network_backward(state, grad_action, spec, ctx.needs_input_grad)
        return (*grads[:5], None, None, *grads[5:])


def popsan_network(obs, mean, std, decoder_weight, decoder_bias, spec: NetworkSpec, stacked, layer_params):
    """Action (B, A) and every layer's spikes (T, B, N_l), encoder first, of the whole PopSAN."""
    contiguous = [t.contiguous() for t in (obs, mean, std, decoder_weight, decoder_bias)]
    outputs = _PopSANNetwork.apply(*contiguous, spec, stacked, *(t.contiguous() for t in layer_params))
    return outputs[0], list(outputs[1:])
