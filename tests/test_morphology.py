"""Morphology: serialisation and the placement the images depend on."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from pi_gym import Leg, Morphology, PIObservation
from pi_gym.adapters import mujoco_state


def test_to_dict_from_dict_round_trip_of_a_discovered_morphology():
    morphology = Morphology.from_mujoco(mujoco_state(gym.make("Ant-v5"))[0])
    again = Morphology.from_dict(morphology.to_dict())
    assert again == morphology
    assert again.legs[0].joints == morphology.legs[0].joints and again.legs[0].foot_offset != (0, 0, 0)


def test_placement_only_form_of_cards_and_shards():
    card = {"legs": [["L", [0, 0]], ["R", [0, 1]]], "grid": [1, 2]}
    morphology = Morphology.from_dict(card)
    assert morphology.placement == ((1, 2), (("L", (0, 0)), ("R", (0, 1))))
    full = Morphology("pelvis", (Leg("L", (0, 0), ("hip",)), Leg("R", (0, 1), ("hip",))), (1, 2))
    assert full.placement == morphology.placement and full != morphology


def test_bad_dictionary_is_refused():
    with pytest.raises(ValueError, match="'grid' and 'legs'"):
        Morphology.from_dict({"legs": []})
    with pytest.raises(ValueError, match=r"\[name, \[row, col\]\], got 'LF'"):
        Morphology.from_dict({"legs": ["LF"], "grid": [1, 1]})
    with pytest.raises(ValueError, match=r"a leg has no entries \['cel'\]; its entries are \['name', 'cell'"):
        Morphology.from_dict({"legs": [{"name": "LF", "cel": [0, 0]}], "grid": [1, 1]})
    with pytest.raises(ValueError, match=r"grid is \(rows, cols\) of the legs' cells, both >= 1; got \(0,\)"):
        Morphology.from_dict({"legs": [["LF", [0, 0]]], "grid": (0,)})


LEGGED = {
    "HalfCheetah-v5": ((2, 1), {"F": ("fthigh", "fshin", "ffoot"), "H": ("bthigh", "bshin", "bfoot")}),
    "Hopper-v5": ((1, 1), {"foot": ("thigh_joint", "leg_joint", "foot_joint")}),
    "Walker2d-v5": (
        (1, 2),
        {
            "foot": ("thigh_joint", "leg_joint", "foot_joint"),
            "foot_left": ("thigh_left_joint", "leg_left_joint", "foot_left_joint"),
        },
    ),
    "Humanoid-v5": (
        (1, 2),
        {"L": ("left_hip_x", "left_hip_y", "left_knee"), "R": ("right_hip_x", "right_hip_y", "right_knee")},
    ),
    "HumanoidStandup-v5": (
        (1, 2),
        {"L": ("left_hip_x", "left_hip_y", "left_knee"), "R": ("right_hip_x", "right_hip_y", "right_knee")},
    ),
    "shimmy:dm_control/walker-walk-v0": (
        (1, 2),
        {"L": ("left_hip", "left_knee", "left_ankle"), "R": ("right_hip", "right_knee", "right_ankle")},
    ),
    "shimmy:dm_control/humanoid-walk-v0": (
        (1, 2),
        {"L": ("left_hip_x", "left_hip_y", "left_knee"), "R": ("right_hip_x", "right_hip_y", "right_knee")},
    ),
    "Ant-v5": (
        (2, 2),
        {
            "LF": ("hip_1", "ankle_1"),
            "RF": ("hip_4", "ankle_4"),
            "LH": ("hip_2", "ankle_2"),
            "RH": ("hip_3", "ankle_3"),
        },
    ),
    # four joints a leg (yaw, pitch, knee, ankle): the first three; front/back, left/right as LF RF / LH RH
    "shimmy:dm_control/quadruped-walk-v0": (
        (2, 2),
        {
            "LF": ("yaw_front_left", "pitch_front_left", "knee_front_left"),
            "RF": ("yaw_front_right", "pitch_front_right", "knee_front_right"),
            "LH": ("yaw_back_left", "pitch_back_left", "knee_back_left"),
            "RH": ("yaw_back_right", "pitch_back_right", "knee_back_right"),
        },
    ),
    "pi_gym/GymQuadruped-go1-v0": (
        (2, 2),
        {
            "LF": ("FL_hip_joint", "FL_thigh_joint", "FL_calf_joint"),
            "RF": ("FR_hip_joint", "FR_thigh_joint", "FR_calf_joint"),
            "LH": ("RL_hip_joint", "RL_thigh_joint", "RL_calf_joint"),
            "RH": ("RR_hip_joint", "RR_thigh_joint", "RR_calf_joint"),
        },
        "trunk",
    ),
}


@pytest.mark.parametrize("env_id", list(LEGGED))
def test_the_joints_of_every_leg(env_id):
    """Shared trunk joints (a humanoid's abdomen) and arms are in no leg; a biped is 1 x 2."""
    grid, joints, *base = LEGGED[env_id]
    morphology = Morphology.from_mujoco(mujoco_state(gym.make(env_id))[0])
    assert morphology.grid == grid
    assert {leg.name: leg.joints for leg in morphology.legs} == joints
    assert morphology.base == (base[0] if base else "torso")


def test_a_planar_robot_reads_its_imu_from_the_base_the_root_joints_move():
    env = PIObservation(gym.make("HalfCheetah-v5"), calibration_steps=50, include_proprio=True)
    _, data = mujoco_state(env)
    env.reset(seed=0)
    data.qvel[:] = 0.0
    data.qvel[2] = 1.3  # rooty: pitch rate about the base's y axis
    sample = env.env._read(None)  # the MuJoCo source reads the state
    np.testing.assert_allclose(sample[env.layout.slices()["base_ang_vel"]], [0.0, 1.3, 0.0], atol=1e-12)
    obs, *_ = env.step(np.zeros(6))
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("env_id", ["InvertedPendulum-v5", "Swimmer-v5"])
def test_a_robot_without_floating_or_planar_base_is_refused(env_id):
    with pytest.raises(ValueError, match=r"no floating base.*no planar one.*Morphology\("):
        Morphology.from_mujoco(mujoco_state(gym.make(env_id))[0])


def test_hexapod_and_biped_get_a_grid():
    def robot(legs: list[tuple[float, float]]) -> mujoco.MjModel:
        bodies = "".join(
            f'<body pos="{x} {y} 0"><joint type="hinge" axis="1 0 0"/>'
            '<geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>'
            f'<body pos="0 0 -0.2"><joint type="hinge" axis="0 1 0"/><geom size="0.02"/></body></body>'
            for x, y in legs
        )
        base = f'<body name="base"><freejoint/><geom size="0.1"/>{bodies}</body>'
        xml = f"<mujoco><worldbody>{base}</worldbody></mujoco>"
        return mujoco.MjModel.from_xml_string(xml)

    hexapod = Morphology.from_mujoco(robot([(x, y) for x in (0.3, 0.0, -0.3) for y in (0.15, -0.15)]))
    assert hexapod.grid == (3, 2) and [leg.name for leg in hexapod.legs] == [
        "LF",
        "RF",
        "LM",
        "RM",
        "LH",
        "RH",
    ]
    biped = Morphology.from_mujoco(robot([(0.0, 0.1), (0.0, -0.1)]))
    assert biped.grid == (1, 2) and [leg.name for leg in biped.legs] == ["L", "R"]
    with pytest.raises(ValueError, match="left and right"):
        Morphology.from_mujoco(robot([(0.3, 0.1), (0.0, 0.1), (-0.3, -0.1)]))
