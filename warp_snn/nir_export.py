"""NIR export of a trained single-stage PopSAN, and a NumPy interpreter of the exported graph.

Graph (`to_nir`): input (encoder spikes, obs_dim * pop_dim) -> [Affine fc_l -> CubaLIF lif_l]
for every hidden layer and the output population -> Affine `decoder` -> output (act_dim).

Mapping of our discrete LIF (dt = 1) onto NIR's continuous CubaLIF
    tau_syn dI/dt = -I + w_in S,   tau_mem dv/dt = (v_leak - v) + r I,   z = [v > v_th] -> v = v_reset
by forward Euler with dt = 1, current first, then voltage from the updated current:
    I_t = (1 - 1/tau_syn) I_(t-1) + (w_in / tau_syn) S_t
    v_t = (1 - 1/tau_mem) v_(t-1) + (v_leak + r I_t) / tau_mem
Ours is c_t = dc c_(t-1) + x_t, v_t = dv v_(t-1) (1 - o_(t-1)) + c_t, so
    tau_syn = 1 / (1 - dc) = 2,  w_in = tau_syn,  tau_mem = 1 / (1 - dv) = 4,  r = tau_mem,
    v_leak = 0,  v_threshold = 0.5,  v_reset = 0,
with S_t = x_t = W s_t + b the Affine output (the bias is a constant input current every step).
Reset: our (1 - o_(t-1)) factor zeroes the *carried* voltage one step after a spike; that is
exactly NIR's "v <- v_reset = 0 when z = 1" applied at the end of the spiking step (our kernels
only keep the pre-reset v_t for the surrogate gradient). A decay of 1 (no leak) has tau = inf and
is rejected.

Non-spiking parts:
- the Gaussian population encoder and its deterministic (soft-reset) or Bernoulli spike generator
  are not NIR primitives; they are stored in the graph metadata (`encoder_*`), and the graph's
  input is the encoder's spike train of `timesteps` steps;
- the rate decoder is the `decoder` Affine (block-diagonal act_dim x act_dim*pop_dim) applied to
  the output spikes at every step; the action is its mean over the T steps
  (mean_t(W_d s_t + b) = W_d mean_t(s_t) + b, the rate readout), then tanh if `decoder_tanh`.
"""

from __future__ import annotations

import pathlib

import numpy as np
import torch

from .popsan import PopSAN

DT = 1.0


def _tau(decay: float, name: str) -> float:
    if not 0.0 <= decay < 1.0:
        raise ValueError(f"to_nir: {name} = {decay} has no finite forward-Euler time constant (needs 0 <= decay < 1)")
    return 1.0 / (1.0 - decay)


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float32)


def to_nir(model: PopSAN, path: str | pathlib.Path | None = None):
    """The spiking part of `model` as a `nir.NIRGraph` (written to `path` as HDF5 when given)."""
    import nir

    if not isinstance(model, PopSAN):
        raise TypeError(f"to_nir exports a single-stage PopSAN, got {type(model).__name__}")
    tau_syn = _tau(model.lif.current_decay, "current_decay")
    tau_mem = _tau(model.lif.voltage_decay, "voltage_decay")
    nodes: dict = {"input": nir.Input(input_type=np.array([model.obs_dim * model.pop_dim]))}
    names = ["input"]
    for index, (synapse, weight) in enumerate(zip(model.synapses, model.synapse_weights())):
        n = synapse.weight.shape[0]
        layer = model.layer_names[index + 1]
        nodes[f"fc_{layer}"] = nir.Affine(weight=_np(weight), bias=_np(synapse.bias))
        full = np.ones(n, dtype=np.float32)
        nodes[f"lif_{layer}"] = nir.CubaLIF(
            tau_syn=full * tau_syn, tau_mem=full * tau_mem, r=full * tau_mem, v_leak=full * 0.0,
            v_threshold=full * model.lif.threshold, v_reset=full * 0.0, w_in=full * tau_syn)
        names += [f"fc_{layer}", f"lif_{layer}"]
    act, pop = model.act_dim, model.pop_dim
    decoder = np.zeros((act, act * pop), dtype=np.float32)
    weight = _np(model.decoder_weight)
    for a in range(act):
        decoder[a, a * pop:(a + 1) * pop] = weight[a]
    nodes["decoder"] = nir.Affine(weight=decoder, bias=_np(model.decoder_bias))
    nodes["output"] = nir.Output(output_type=np.array([act]))
    names += ["decoder", "output"]
    metadata = {
        "source": "warp_snn.PopSAN",
        "dt": DT,
        "discretisation": "forward Euler, dt = 1: current then voltage from the updated current; "
                          "v <- v_reset at the end of a spiking step",
        "timesteps": int(model.timesteps),
        "readout": "action = mean over the timesteps of the decoder output (tanh after it if decoder_tanh)",
        "decoder_tanh": int(model.decoder_tanh),
        "encoder": "gaussian population: A = exp(-0.5 ((o - mean) / std)^2) per (obs dim, neuron); "
                   "deterministic: v += A, spike = v > threshold, v -= threshold * spike; bernoulli: spike ~ B(A)",
        "encoder_encoding": model.encoding,
        "encoder_mean": _np(model.encoder_mean),
        "encoder_std": _np(model.encoder_std),
        "encoder_threshold": float(model.encoder_params.threshold),
    }
    graph = nir.NIRGraph(nodes=nodes, edges=list(zip(names[:-1], names[1:])), metadata=metadata)
    if path is not None:
        nir.write(str(path), graph)
    return graph


def nir_encoder_spikes(graph, obs: np.ndarray) -> np.ndarray:
    """The deterministic encoder of the graph metadata: obs (B, D) -> spikes (T, B, D * P)."""
    meta = graph.metadata
    mean, std = np.asarray(meta["encoder_mean"]), np.asarray(meta["encoder_std"])
    threshold, timesteps = float(meta["encoder_threshold"]), int(meta["timesteps"])
    z = (obs[:, :, None].astype(np.float32) - mean) / std
    a = np.exp(np.float32(-0.5) * z * z).reshape(obs.shape[0], -1)
    v = np.zeros_like(a)
    out = []
    for _ in range(timesteps):
        v = v + a
        s = (v > threshold).astype(np.float32)
        v = v - np.float32(threshold) * s
        out.append(s)
    return np.stack(out)


def _topological_order(graph) -> list[str]:
    incoming = {name: [src for src, dst in graph.edges if dst == name] for name in graph.nodes}
    order, done = [], set()
    while len(order) < len(graph.nodes):
        ready = [n for n in graph.nodes if n not in done and all(s in done for s in incoming[n])]
        if not ready:
            raise ValueError("simulate_nir: the graph has a cycle")
        order += ready
        done.update(ready)
    return order


def simulate_nir(graph, input_spikes: np.ndarray, dt: float = DT) -> dict[str, np.ndarray]:
    """Run the graph on input (T, B, N) with our discretisation; returns every node's output (T, B, ...).

    Supports Input, Output, Affine, Linear and CubaLIF (forward Euler, see the module docstring).
    """
    import nir

    order = _topological_order(graph)
    incoming = {name: [src for src, dst in graph.edges if dst == name] for name in graph.nodes}
    outputs: dict[str, np.ndarray] = {}
    for name in order:
        node = graph.nodes[name]
        x = input_spikes if isinstance(node, nir.Input) else sum(outputs[s] for s in incoming[name])
        if isinstance(node, (nir.Input, nir.Output)):
            y = x
        elif isinstance(node, nir.Affine):
            y = x @ node.weight.T + node.bias
        elif isinstance(node, nir.Linear):
            y = x @ node.weight.T
        elif isinstance(node, nir.CubaLIF):
            current_keep = (1.0 - dt / node.tau_syn).astype(np.float32)
            current_in = (node.w_in * dt / node.tau_syn).astype(np.float32)
            voltage_keep = (1.0 - dt / node.tau_mem).astype(np.float32)
            voltage_in = (node.r * dt / node.tau_mem).astype(np.float32)
            leak = (node.v_leak * dt / node.tau_mem).astype(np.float32)
            i = np.zeros_like(x[0])
            v = np.zeros_like(x[0])
            spikes = []
            for x_t in x:
                i = current_keep * i + current_in * x_t
                v = voltage_keep * v + leak + voltage_in * i
                z = (v > node.v_threshold).astype(np.float32)
                v = np.where(z > 0, node.v_reset, v).astype(np.float32)
                spikes.append(z)
            y = np.stack(spikes)
        else:
            raise NotImplementedError(f"simulate_nir: node type {type(node).__name__} ({name}) is not supported")
        outputs[name] = y.astype(np.float32)
    return outputs


def nir_action(graph, outputs: dict[str, np.ndarray]) -> np.ndarray:
    """The rate readout of the metadata: mean over T of the output node, tanh if decoder_tanh."""
    out_name = next(n for n, node in graph.nodes.items() if type(node).__name__ == "Output")
    action = outputs[out_name].mean(axis=0)
    return np.tanh(action) if int(graph.metadata.get("decoder_tanh", 0)) else action
