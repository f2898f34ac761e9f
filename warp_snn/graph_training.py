"""The PopSAN's training forward and backward replayed from two CUDA graphs (`PopSAN(graph_training=True)`).

At 4096 rows the eager whole-network Function is bound by the host: tens of launches and autograd's
bookkeeping per forward+backward, while the GPU work is a fraction of that. A PPO update runs the same
minibatch shape 20 times per iteration, so both passes are captured once per (batch, T, spec) and
replayed: the forward graph reads the observations from a static buffer and the parameters in place
(optimizer steps need no re-capture; the TF32 split of the weights is recomputed inside the graph), the
backward graph reads dL/d(action) from another and leaves every gradient in static buffers, which the
autograd node hands on as copies.

The forward's outputs (voltages, spikes) live in the graph's buffers until the next replay, so a second
training forward of the same shape before the first one's backward would overwrite them: each replay
counts a generation, and a backward whose forward is no longer the latest recomputes both passes eagerly
(correct, just not fast). Only the deterministic encoder is captured (a captured Bernoulli seed would
repeat), only parameter gradients are produced (observations that need gradients take the eager path).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .network import NetworkSpec, NetworkState, network_backward, network_forward


# gradients the captured backward produces: not obs (0), the spec (5) or the split cache (6), all parameters
def _needs(n_params: int) -> tuple[bool, ...]:
    return (False, True, True, True, True, False, False) + (True,) * n_params


@dataclass
class CapturedStep:
    """One (batch, T, spec)'s graphs and their static buffers."""

    forward: torch.cuda.CUDAGraph | EmulatedGraph
    backward: torch.cuda.CUDAGraph | EmulatedGraph
    obs: torch.Tensor
    grad_action: torch.Tensor
    state: NetworkState
    grads: tuple
    generation: int = 0


def _tensors(tree):
    """The tensors of a nested tuple, in order (None skipped)."""
    for item in tree:
        if isinstance(item, torch.Tensor):
            yield item
        elif isinstance(item, tuple):
            yield from _tensors(item)


def _computed(state: NetworkState) -> tuple:
    """What a forward computes (not the inputs and parameters it holds)."""
    return state.stimulation, state.rates, state.action, state.layers, state.voltages, state.stacked


class EmulatedGraph:
    """A CUDA graph's semantics without CUDA (for tests on the CPU): replay re-runs the captured function
    and copies its outputs into the buffers the capture returned."""

    def __init__(self, fn, outputs):
        self._fn, self._outputs = fn, list(_tensors(outputs))

    def replay(self) -> None:
        for static, fresh in zip(self._outputs, _tensors(self._fn()), strict=True):
            static.copy_(fresh)


def capture(obs, mean, std, decoder_weight, decoder_bias, spec: NetworkSpec, stack_weights, layer_params,
            emulate: bool = False) -> CapturedStep:
    """Capture forward and backward for `obs`'s shape; `stack_weights()` returns the split weights (or None),
    recomputed inside the capture so that every replay splits the current weights. `emulate` stands
    `EmulatedGraph`s in for the CUDA graphs."""
    device = obs.device
    static_obs = obs.detach().clone()
    static_grad = torch.zeros(obs.shape[0], decoder_weight.shape[0], device=device, dtype=obs.dtype)
    needs = _needs(len(layer_params))
    params = tuple(t.detach() for t in layer_params)
    tensors = tuple(t.detach() for t in (mean, std, decoder_weight, decoder_bias))

    def forward() -> NetworkState:
        return network_forward(static_obs, *tensors, spec, stack_weights(), params, store=True)

    if emulate:
        with torch.no_grad():
            state = forward()
            grads = network_backward(state, static_grad, spec, needs)
        return CapturedStep(EmulatedGraph(lambda: _computed(forward()), _computed(state)), EmulatedGraph(
            lambda: network_backward(state, static_grad, spec, needs), grads), static_obs, static_grad, state, grads)
    side = torch.cuda.Stream(device=device)
    side.wait_stream(torch.cuda.current_stream(device))
    with torch.no_grad(), torch.cuda.stream(side):
        for _ in range(2):  # loads the kernels, records the launch commands, sets up cuBLAS workspaces
            network_backward(forward(), static_grad, spec, needs)
    torch.cuda.current_stream(device).wait_stream(side)
    forward_graph, backward_graph = torch.cuda.CUDAGraph(), torch.cuda.CUDAGraph()
    with torch.no_grad():
        with torch.cuda.graph(forward_graph):
            state = forward()
        with torch.cuda.graph(backward_graph, pool=forward_graph.pool()):
            grads = network_backward(state, static_grad, spec, needs)
    return CapturedStep(forward_graph, backward_graph, static_obs, static_grad, state, grads)


class _GraphedPopSANNetwork(torch.autograd.Function):
    @staticmethod
    def forward(ctx, obs, mean, std, decoder_weight, decoder_bias, step: CapturedStep, spec: NetworkSpec,
                stack_weights, *layer_params):
        step.obs.copy_(obs)
        step.forward.replay()
        step.generation += 1
        ctx.step, ctx.generation, ctx.spec, ctx.stack_weights = step, step.generation, spec, stack_weights
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(obs, mean, std, decoder_weight, decoder_bias, *layer_params)
        batch = obs.shape[0]
        outputs = [l.view(spec.timesteps, batch, -1) for l in step.state.layers]
        ctx.mark_non_differentiable(*outputs)
        return (step.state.action.clone(), *outputs)

    @staticmethod
    def backward(ctx, grad_action, *_grad_spikes):
        saved = ctx.saved_tensors
        n_params = len(saved) - 5
        if grad_action is None:
            return (None,) * (8 + n_params)
        step = ctx.step
        if ctx.generation == step.generation:
            step.grad_action.copy_(grad_action)
            step.backward.replay()
            grads = tuple(g.clone() for g in step.grads[1:])
        else:  # a later forward replayed over this one's buffers: recompute this one eagerly
            obs, mean, std, decoder_weight, decoder_bias, *params = saved
            state = network_forward(obs, mean, std, decoder_weight, decoder_bias, ctx.spec, ctx.stack_weights(),
                                    params, store=True)
            grads = network_backward(state, grad_action, ctx.spec, _needs(n_params))[1:]
        needs = ctx.needs_input_grad
        mean_grad, std_grad, dec_w_grad, dec_b_grad, *param_grads = grads
        param_grads = [g if needs[8 + i] else None for i, g in enumerate(param_grads)]
        return (None, mean_grad if needs[1] else None, std_grad if needs[2] else None,
                dec_w_grad if needs[3] else None, dec_b_grad if needs[4] else None, None, None, None, *param_grads)


class TrainingGraphs:
    """The captured steps of one module, by (batch, T, spec, device); `emulate=True` captures
    `EmulatedGraph`s (tests on the CPU)."""

    def __init__(self, emulate: bool = False):
        self._steps: dict = {}
        self.emulate = emulate

    def clear(self) -> None:
        self._steps = {}

    def __len__(self) -> int:
        return len(self._steps)

    def run(self, obs, mean, std, decoder_weight, decoder_bias, spec: NetworkSpec, stack_weights, layer_params):
        """Action (B, A) and every layer's spikes (T, B, N_l), as `popsan_network` returns them."""
        key = (obs.shape[0], obs.device, spec)
        step = self._steps.get(key)
        if step is None:
            step = self._steps[key] = capture(obs, mean, std, decoder_weight, decoder_bias, spec, stack_weights,
                                              layer_params, self.emulate)
        contiguous = [t.contiguous() for t in (obs, mean, std, decoder_weight, decoder_bias)]
        outputs = _GraphedPopSANNetwork.apply(*contiguous, step, spec, stack_weights,
                                              *(t.contiguous() for t in layer_params))
        return outputs[0], list(outputs[1:])
