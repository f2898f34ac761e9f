"""`python tools/profile.py snn`: PopSAN warp backend vs the torch reference loop vs an ELU MLP.

Times forward (inference, no autograd) and forward+backward of a (512, 256, 128) network,
obs 48 (`obs=`; 235 is A1 rough's) -> 12 actions, for batch 4096 and 32768 and T in {1, 3, 5}. CUDA events on the GPU
(median of `reps` after `warmup`), perf_counter on the CPU. Options: batch=4096,32768
timesteps=1,3,5 hidden=512,256,128 reps=30 warmup=5 obs=48 device=cuda:0 graph=true trace=false
(`trace=true` also prints torch.profiler's table of the warp backend's forward and forward+backward
at the first batch size and the last T: where the host and the GPU spend their time). On CUDA the
'graph' columns replay the inference forward, and forward+backward, from CUDA graphs.

"""

from __future__ import annotations

import statistics
import time

import torch
from torch import nn

from .popsan import PopSAN


def _parse(argv: list[str]) -> dict:
    opts = {"batch": "4096,32768", "timesteps": "1,3,5", "hidden": "512,256,128", "reps": "30",
            "warmup": "5", "obs": "48", "device": "cuda:0" if torch.cuda.is_available() else "cpu", "graph": "true",
            "trace": "false"}
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep or key not in opts:
            raise SystemExit(f"profile snn: unknown option {arg!r}; options: {', '.join(opts)}")
        opts[key] = value
    return opts


def elu_mlp(obs_dim: int, hidden: tuple[int, ...], act_dim: int) -> nn.Sequential:
    layers, size = [], obs_dim
    for h in hidden:
        layers += [nn.Linear(size, h), nn.ELU()]
        size = h
    layers.append(nn.Linear(size, act_dim))
    return nn.Sequential(*layers)


def time_call(fn, device: torch.device, reps: int, warmup: int) -> float:
    """Median seconds per call of `fn`."""
    for _ in range(warmup):
        fn()
    samples = []
    if device.type == "cuda":
        torch.cuda.synchronize(device)
        for _ in range(reps):
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record()
            fn()
            end.record()
            end.synchronize()
            samples.append(start.elapsed_time(end) / 1e3)
    else:
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def graph_mismatch(snn: PopSAN, obs: torch.Tensor, weights: torch.Tensor) -> tuple[float, float]:
    """(max |action diff|, max |grad diff| / max |grad|) of graph_training against the eager warp path on
    the same batch: the graphs' numbers must be the eager ones, or their timing means nothing."""
    def run(graphed: bool):
        snn.graph_training = graphed
        for _ in range(3 if graphed else 1):  # capture, then replays
            snn.zero_grad(set_to_none=True)
            actions = snn(obs)
            (actions * weights).sum().backward()
        return actions.detach().clone(), [p.grad.detach().clone() for p in snn.parameters()]

    eager_a, eager_g = run(False)
    graph_a, graph_g = run(True)
    snn.graph_training = False
    scale = max(float(g.abs().max()) for g in eager_g)
    grad_diff = max(float((a - b).abs().max()) for a, b in zip(eager_g, graph_g, strict=True))
    return float((eager_a - graph_a).abs().max()), grad_diff / max(scale, 1e-30)


def print_trace(label: str, fn, device: torch.device, reps: int = 10) -> None:
    """torch.profiler's per-op table of `reps` calls of `fn` (after 3 warm-up calls)."""
    from torch.profiler import ProfilerActivity, profile  # noqa: PLC0415

    for _ in range(3):
        fn()
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if device.type == "cuda" else [])
    with profile(activities=activities) as prof:
        for _ in range(reps):
            fn()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
    sort = "self_cuda_time_total" if device.type == "cuda" else "self_cpu_time_total"
    print(f"# trace: {label}, {reps} calls")
    print(prof.key_averages().table(sort_by=sort, row_limit=25, max_name_column_width=60), flush=True)


def main(argv: list[str]) -> int:
    opts = _parse(argv)
    device = torch.device(opts["device"])
    hidden = tuple(int(h) for h in opts["hidden"].split(","))
    obs_dim = int(opts["obs"])
    reps, warmup = int(opts["reps"]), int(opts["warmup"])
    use_graph = opts["graph"].lower() in ("1", "true", "yes") and device.type == "cuda"
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
    print(f"# PopSAN benchmark on {name} ({device}), torch {torch.__version__}, hidden {hidden}, obs {obs_dim} -> 12")
    print("# median of %d calls after %d warm-up, %s" % (reps, warmup, "CUDA events" if device.type == "cuda"
                                                         else "perf_counter"))
    print("# times in ms; 'warp' = fused kernels, synapse products chosen automatically (tf32_split='auto'),"
          " 'warp32' = plain fp32 cuBLAS, 'warptf32' = TF32-split tensor-core products (fp32 accuracy),"
          " 'graph' = PopSAN(graph_inference=True): the inference forward replayed from a CUDA graph;"
          " 'fb graph' = PopSAN(graph_training=True): forward and backward replayed from CUDA graphs")
    graph_cols = ["fwd graph"] if use_graph else []
    cols = ["fwd warp", "fwd warp32", "fwd warptf32"] + graph_cols + [
            "fwd torch", "fwd mlp", "fb warp", "fb warp32", "fb warptf32"] + (["fb graph"] if use_graph else []) + [
            "fb torch", "fb mlp"]
    ratios = ["fwd torch/warp"] + (["fwd torch/graph"] if use_graph else []) + ["fwd warp/mlp",
              "fb torch/warp"] + (["fb torch/graph"] if use_graph else []) + ["fb warp/mlp"]
    print(f"{'batch':>6} {'T':>2} " + " ".join(f"{c:>10}" for c in cols) + " | " + " ".join(f"{r:>15}" for r in ratios))
    torch.manual_seed(0)
    if opts["trace"].lower() in ("1", "true", "yes"):
        batch = int(opts["batch"].split(",")[0])
        timesteps = int(opts["timesteps"].split(",")[-1])
        snn = PopSAN(obs_dim, 12, hidden_dims=hidden, timesteps=timesteps, check_inputs=False, device=device)
        obs = torch.randn(batch, obs_dim, device=device)
        weights = torch.randn(batch, 12, device=device)

        def fwd():
            with torch.no_grad():
                snn(obs)

        def fwd_bwd():
            snn.zero_grad(set_to_none=True)
            (snn(obs) * weights).sum().backward()

        print_trace(f"warp forward, batch {batch}, T={timesteps}", fwd, device)
        print_trace(f"warp forward+backward, batch {batch}, T={timesteps}", fwd_bwd, device)
    for batch in (int(b) for b in opts["batch"].split(",")):
        for timesteps in (int(t) for t in opts["timesteps"].split(",")):
            snn = PopSAN(obs_dim, 12, hidden_dims=hidden, timesteps=timesteps, check_inputs=False, device=device)
            mlp = elu_mlp(obs_dim, hidden, 12).to(device)
            obs = torch.randn(batch, obs_dim, device=device)
            weights = torch.randn(batch, 12, device=device)

            def forward(model):
                def run():
                    with torch.no_grad():
                        model(obs)
                return run

            def forward_backward(model):
                def run():
                    model.zero_grad(set_to_none=True)
                    (model(obs) * weights).sum().backward()
                return run

            t = {}
            for label, backend, split in (("warp", "warp", "auto"), ("warp32", "warp", False),
                                          ("warptf32", "warp", True), ("torch", "torch", False)):
                snn.backend, snn.tf32_split = backend, split
                t[f"fwd {label}"] = time_call(forward(snn), device, reps, warmup)
                t[f"fb {label}"] = time_call(forward_backward(snn), device, reps, warmup)
            t["fwd mlp"] = time_call(forward(mlp), device, reps, warmup)
            t["fb mlp"] = time_call(forward_backward(mlp), device, reps, warmup)
            if use_graph:
                snn.backend, snn.tf32_split, snn.graph_inference = "warp", "auto", True
                try:
                    t["fwd graph"] = time_call(forward(snn), device, reps, warmup)
                except Exception as exc:  # report and go on: the eager numbers still stand
                    print(f"# CUDA graph capture failed: {type(exc).__name__}: {exc}", flush=True)
                    t["fwd graph"] = float("nan")
                snn.graph_inference = False
                snn.graph_training = True
                try:
                    t["fb graph"] = time_call(forward_backward(snn), device, reps, warmup)
                except Exception as exc:  # report and go on, as above
                    print(f"# training CUDA graph capture failed: {type(exc).__name__}: {exc}", flush=True)
                    t["fb graph"] = float("nan")
                snn.graph_training = False
                mismatch = graph_mismatch(snn, obs, weights) if t["fb graph"] == t["fb graph"] else None  # ran
            r = {"fwd torch/warp": t["fwd torch"] / t["fwd warp"], "fwd warp/mlp": t["fwd warp"] / t["fwd mlp"],
                 "fb torch/warp": t["fb torch"] / t["fb warp"], "fb warp/mlp": t["fb warp"] / t["fb mlp"]}
            if use_graph:
                r["fwd torch/graph"] = t["fwd torch"] / t["fwd graph"]
                r["fb torch/graph"] = t["fb torch"] / t["fb graph"]
            print(f"{batch:>6} {timesteps:>2} " + " ".join(f"{t[c] * 1e3:>10.3f}" for c in cols) + " | "
                  + " ".join(f"{r[k]:>15.2f}" for k in ratios), flush=True)
            if use_graph and mismatch is not None:
                print(f"# fb graph vs eager warp, batch {batch}, T={timesteps}: actions max |diff| {mismatch[0]:.3g}, "
                      f"gradients max |diff| / max |grad| {mismatch[1]:.3g}", flush=True)
    return 0
