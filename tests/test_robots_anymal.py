"""ANYmal B and C: model facts against the reference, and standing for 2 s with zero actions."""

from __future__ import annotations

import pytest
import torch

import tasks
from tasks.robots import build_robot

# robots.md: URDF masses after the density-0 fix; joint order LF, RF, LH, RH x (HAA, HFE, KFE)
FACTS = {"anymal_b": 30.475, "anymal_c": 52.135}
ORDER = [f"{leg}_{j}" for leg in ("LF", "RF", "LH", "RH") for j in ("HAA", "HFE", "KFE")]


@pytest.mark.parametrize("task", ["anymal_b", "anymal_c"])
def test_model_mass_joints_and_feet(task):
    builder, info = build_robot(tasks.get_cfg(task))
    mass = sum(builder.body_mass)
    assert mass == pytest.approx(FACTS[task], rel=0.01)
    assert info.joint_names == ORDER
    assert len(info.feet_bodies) == 4
    assert [info.body_names[b] for b in info.termination_bodies] == ["base"]
    assert info.kp.tolist() == [80.0] * 12 and info.kd.tolist() == [2.0] * 12
    front_hfe = info.default_dof_pos[ORDER.index("LF_HFE")]
    hind_kfe = info.default_dof_pos[ORDER.index("RH_KFE")]
    assert front_hfe == pytest.approx(0.4) and hind_kfe == pytest.approx(0.8)


@pytest.mark.parametrize("task, overrides", [("anymal_c_flat", {}), ("anymal_b", {"terrain.mesh_type": "plane",
                                                                                 "terrain.measure_heights": False})])
def test_stands_two_seconds_with_zero_actions(task, overrides):
    still = {"domain_rand.push_robots": False, "domain_rand.randomize_friction": False,
             "domain_rand.randomize_base_mass": False, "init_state.joint_pos_scale_range": (1.0, 1.0),
             "init_state.base_vel_range": 0.0}
    env = tasks.make(task, num_envs=2, device="cpu", **still, **overrides)
    zeros = torch.zeros(2, 12)
    heights = []
    for _ in range(100):  # 2 s at 50 Hz
        _, _, done, _ = env.step(zeros)
        assert not done.any(), "nothing may terminate while standing"
        heights.append(env.base_pos_t[:, 2].clone())
    h = torch.stack(heights[25:])
    # reference standing heights: ANYmal C 0.549, B 0.497 at legged_gym's default angles, rigid joints;
    # with PD Kp 80 (no actuator network) the knees give ~0.5 rad under 52 kg and the base sags ~10 cm
    assert (h > 0.35).all() and (h < 0.65).all(), (h.min(), h.max())
    assert h[-1].std() < 0.03
