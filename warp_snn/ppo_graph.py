"""PPO's minibatch step replayed from one CUDA graph (`ppo.graph_update=true`).

Why: on the GPU rsl-rl's update is bound by the host, not the card. Each of its 20 minibatch steps queues a
few hundred small kernels (two MLPs forward and backward, the losses, clipping, Adam) from Python, and the MLP
update measured 55 ms of CUDA time in 182 ms of wall time (H200, docs/benchmarks.md). Captured once, a step
is one graph launch. What changes from step to step is data only: the minibatch, which rsl-rl's generator
gathers and `run` copies into the tensors the graph was captured on, and the learning rate, which
`warp_snn.ppo_loop.DeviceRate` keeps in a device tensor that the captured (fused, capturable) Adam reads.

The first update runs eagerly on a side stream (it creates the optimizer's state and the library workspaces
that a capture must find in place: PyTorch's rule for capturing whole networks); the second captures the step
on its first minibatch and replays it for every minibatch from then on. On the CPU (no graphs) `run` takes
the same path through the copied tensors eagerly: the steps are then those of the plain update exactly (the
tests check it), which is what the captured graph replays on CUDA.

What a captured step cannot hold is refused when the algorithm is built: RND, symmetry augmentation,
per-minibatch advantage normalisation and multi-GPU all-reduces. The actor's update forward must be
PyTorch alone (an MLP, or a PopSAN decoding its stored rates, `policy.readout_cache`): the command line's
check refuses the rest (tasks/cli.py).
"""

from __future__ import annotations

import torch


def _copy_batch(dst, src) -> None:
    """Copy minibatch `src`'s tensors into `dst`'s (same shapes): what the captured step reads."""
    dst.observations.update_(src.observations)
    for name in ("actions", "values", "advantages", "returns", "old_actions_log_prob"):
        getattr(dst, name).copy_(getattr(src, name))
    for d, s in zip(dst.old_distribution_params, src.old_distribution_params, strict=True):
        d.copy_(s)


def _clone_batch(batch):
    """A minibatch whose tensors are the captured step's inputs, first holding `batch`'s values."""
    return type(batch)(
        observations=batch.observations.clone(),
        actions=batch.actions.clone(),
        values=batch.values.clone(),
        advantages=batch.advantages.clone(),
        returns=batch.returns.clone(),
        old_actions_log_prob=batch.old_actions_log_prob.clone(),
        old_distribution_params=tuple(p.clone() for p in batch.old_distribution_params),
    )


class GraphedMinibatchStep:
    """Runs `alg.minibatch_step` eagerly through the first update, then from one captured CUDA graph."""

    def __init__(self, alg) -> None:
        if alg.rnd or alg.symmetry or alg.is_multi_gpu:
            raise ValueError("ppo.graph_update: RND, symmetry and multi-GPU updates cannot be captured")
        if alg.normalize_advantage_per_mini_batch:  # rebinds the batch's advantages: later copies would miss
            raise ValueError("ppo.graph_update: per-minibatch advantage normalisation is not supported")
        if alg.actor.is_recurrent or alg.critic.is_recurrent:
            raise ValueError("ppo.graph_update: recurrent actors or critics are not supported")
        self.alg = alg
        self.cuda = torch.device(alg.device).type == "cuda"
        self.updates_done = 0
        self.static = None
        self.graph = None
        self.captured_adaptive = None
        self.side_stream = torch.cuda.Stream(device=alg.device) if self.cuda else None

    def run(self, batch, tally, adaptive: bool) -> None:
        alg = self.alg
        if self.updates_done == 0:  # warm-up: eager, on a side stream on CUDA
            if not self.cuda:
                return self._eager(batch, tally, adaptive)
            self.side_stream.wait_stream(torch.cuda.current_stream(alg.device))
            with torch.cuda.stream(self.side_stream):
                self._eager(batch, tally, adaptive)
            torch.cuda.current_stream(alg.device).wait_stream(self.side_stream)
            return None
        if self.static is None:
            self.static = _clone_batch(batch)
        else:
            _copy_batch(self.static, batch)
        if not self.cuda:
            return self._eager(self.static, tally, adaptive)
        if self.graph is None or self.captured_adaptive != adaptive:
            self._capture(tally, adaptive)
        self.graph.replay()
        return None

    def _eager(self, batch, tally, adaptive: bool) -> None:
        self.alg.optimizer.zero_grad()
        self.alg.minibatch_step(batch, tally, adaptive)

    def _capture(self, tally, adaptive: bool) -> None:
        """Capture one step on the static minibatch. Gradients are set to None first, so the captured
        backward writes them afresh at every replay instead of adding to the last step's."""
        self.alg.optimizer.zero_grad(set_to_none=True)
        graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(graph):
            self.alg.minibatch_step(self.static, tally, adaptive)
        self.graph, self.captured_adaptive = graph, adaptive

    def update_done(self) -> None:
        self.updates_done += 1
