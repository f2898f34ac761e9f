"""Export a trained actor for deployment: TorchScript and ONNX, each checked against the module.

The ONNX file carries what a robot-side runner needs as metadata (JSON strings): joint order,
default joint angles, PD gains, action scale, observation size, policy rate.
"""

from __future__ import annotations

import json
import os

import torch


def _reference(actor, obs: torch.Tensor) -> torch.Tensor:
    from tensordict import TensorDict  # noqa: PLC0415

    from_flat = getattr(actor, "tensordict_from_flat", None)  # RMA actors: [policy row, history / factors]
    obs = obs.to(next(actor.parameters()).device)
    td = from_flat(obs) if from_flat is not None else TensorDict({actor.obs_groups[0]: obs}, batch_size=[obs.shape[0]])
    with torch.no_grad():
        return actor(td).cpu()


def export_torchscript(actor, path: str, check_obs: torch.Tensor) -> float:
    """Script the actor (CPU) into `path`; returns max |scripted - module| on `check_obs`."""
    module = actor.as_jit().to("cpu").eval()
    scripted = torch.jit.script(module)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    scripted.save(path)
    loaded = torch.jit.load(path)
    with torch.no_grad():
        out = loaded(check_obs.cpu())
    return float((out - _reference(actor, check_obs)).abs().max())


def export_onnx(actor, path: str, check_obs: torch.Tensor, metadata: dict) -> float:
    """Export to ONNX (opset 17) with `metadata`; returns max |onnxruntime - module| on `check_obs`."""
    import onnx  # noqa: PLC0415
    import onnxruntime  # noqa: PLC0415

    module = actor.as_onnx(verbose=False).to("cpu").eval()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    dummy = torch.zeros(1, getattr(module, "input_size", actor.obs_dim))
    torch.onnx.export(module, (dummy,), path, input_names=["obs"], output_names=["actions"],
                      dynamic_axes={"obs": {0: "batch"}, "actions": {0: "batch"}}, opset_version=17,
                      dynamo=False)
    model = onnx.load(path)
    for key, value in metadata.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, json.dumps(value)
    onnx.save(model, path)
    session = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
    (out,) = session.run(["actions"], {"obs": check_obs.cpu().numpy()})
    return float((torch.from_numpy(out) - _reference(actor, check_obs)).abs().max())


def onnx_metadata(path: str) -> dict:
    import onnx  # noqa: PLC0415

    return {p.key: json.loads(p.value) for p in onnx.load(path).metadata_props}
