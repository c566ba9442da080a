"""Morphology: serialisation and the placement the images depend on."""

from __future__ import annotations

import gymnasium as gym
import pytest

from pi_gym import Leg, Morphology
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
