"""The contact head deployed: ONNX export, backends, sample-rate checks, calibration error, LightCNN, and
heads of raw windows."""

from __future__ import annotations

import copy
import json
import shutil
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import onnxruntime
import pytest
import torch

from pi_gym import PIObservation
from pi_gym.contact import ContactHead, LightCNN, contact_probabilities, expected_calibration_error
from pi_gym.contact.card import ModelSpec
from pi_gym.contact.head import load_model, resolve_backend
from pi_gym.datasets.tiles import pi_tiles
from pi_gym.envs import LocomotionEnv
from pi_gym.sources import WINDOW_KEY
from pi_gym.timing import DEFAULT_CONTROL_DT


def _observations(robot: str, head: ContactHead, steps: int = 12) -> dict[str, np.ndarray]:
    """A batch of real PI observations of ``robot`` under random actions, the reset one first."""
    env = PIObservation(LocomotionEnv(robot), bounds=head.bounds(robot))
    env.action_space.seed(0)
    batch = [env.reset(seed=0)[0]]
    batch += [env.step(env.action_space.sample())[0] for _ in range(steps - 1)]
    env.close()
    return {k: np.stack([o[k] for o in batch]) for k in head.signals}


@pytest.mark.parametrize(("name", "robot"), [("b2", "b2"), ("quadrupeds", "mini_cheetah")])
def test_exported_graph_matches_predict_on_real_observations(name, robot, tmp_path):
    head = ContactHead.from_pretrained(name, backend="torch")
    obs = _observations(robot, head)
    session = onnxruntime.InferenceSession(head.export_onnx(tmp_path / "head.onnx"))
    assert [(i.name, i.type) for i in session.get_inputs()] == [(s, "tensor(uint8)") for s in head.signals]
    assert session.get_inputs()[0].shape == ["batch", 3, 40, 40]
    card = json.loads(session.get_modelmeta().custom_metadata_map["pi_gym_card"])
    assert card == {**head.card.to_dict(), "control_dt": 0.02}
    expected = head.predict(obs)
    assert not head.model.training  # exporting leaves the head's own model as it was: dropout off
    for batch in (1, len(expected)):  # the batch size is free
        (p,) = session.run(None, {s: obs[s][:batch] for s in head.signals})
        assert p.shape == (batch, len(head.legs)) and p.dtype == np.float32
        np.testing.assert_allclose(p, expected[:batch], atol=1e-4, rtol=0)
    # the probabilities move from step to step, so the comparison is not between two constants
    assert np.ptp(expected, axis=0).max() > 0.05
    fast = ContactHead.from_pretrained(name, backend="onnxruntime")
    np.testing.assert_allclose(fast.predict(obs), expected, atol=1e-4, rtol=0)
    copied = copy.deepcopy(fast)  # as gymnasium records a wrapper's arguments; the session is rebuilt
    np.testing.assert_allclose(copied.predict(obs), expected, atol=1e-4, rtol=0)
    np.testing.assert_allclose(fast.predict({s: obs[s][3] for s in head.signals}), expected[3:4], atol=1e-4)


def test_missing_images_are_refused_by_predict_and_by_the_graph(tmp_path):
    head = ContactHead.from_pretrained("b2")
    obs = _observations("b2", head, steps=2)
    partial = {k: v for k, v in obs.items() if k != "foot_vel"}
    with pytest.raises(ValueError, match=r"lacks \['foot_vel'\]"):
        head.predict(partial)
    session = onnxruntime.InferenceSession(head.export_onnx(tmp_path / "b2.onnx"))
    with pytest.raises(ValueError, match="foot_vel"):  # what a robot that forgets an image is told
        session.run(None, partial)


def test_a_card_that_does_not_fit_its_model_is_refused_before_export():
    model, card = load_model("b2")
    with pytest.raises(ValueError, match=r"takes 18 PI tiles, but its signals .* give 14"):
        ContactHead(model, replace(card, signals=card.signals[1:]))


def test_torch_backend_is_the_model_itself_and_temperature_divides_the_logits(tmp_path):
    model, card = load_model("b2-concat")
    card = replace(card, temperature=1.0)  # as a card without a temperature reads
    obs = _observations("b2", ContactHead(model, card), steps=4)
    with torch.inference_mode():
        logits = model(torch.from_numpy(pi_tiles(obs, ContactHead(model, card).layout)))
    torch_head = ContactHead(model, card, backend="torch")
    assert np.array_equal(torch_head.predict(obs), contact_probabilities(logits).numpy())
    warm = replace(card, temperature=2.0)
    expected = contact_probabilities(logits / 2.0).numpy()
    assert np.array_equal(ContactHead(model, warm, backend="torch").predict(obs), expected)
    fast = ContactHead(model, warm, backend="onnxruntime")
    np.testing.assert_allclose(fast.predict(obs), expected, atol=1e-4)
    assert not np.allclose(expected, torch_head.predict(obs), atol=1e-3)
    with pytest.raises(ValueError, match="backend must be 'auto', 'torch' or 'onnxruntime', got 'tvm'"):
        resolve_backend("tvm")
    assert resolve_backend("auto") == "onnxruntime"  # installed here, and the faster


def test_head_refuses_an_env_at_another_sample_rate(tmp_path):
    assert ContactHead.from_pretrained("b2").card.control_dt == 0.02  # recorded from its shards
    old = tmp_path / "old"
    shutil.copytree(Path(str(resources.files("pi_gym") / "contact" / "pretrained" / "b2-concat")), old)
    card_path = old / "card.json"
    raw = json.loads(card_path.read_text())
    card_path.write_text(json.dumps({k: v for k, v in raw.items() if k != "control_dt"}))
    head = ContactHead.from_pretrained(old)  # a card without control_dt: the default
    assert head.card.control_dt == head.control_dt == DEFAULT_CONTROL_DT == 0.02
    with pytest.raises(ValueError, match=r"sampled every 0.02 s \(50 Hz\); this env steps every 0.01 s"):
        PIObservation(LocomotionEnv("b2", control_dt=0.01), contact_head=head)
    model, card = load_model(old)
    at_100_hz = ContactHead(model, replace(card, control_dt=0.01))
    env = PIObservation(LocomotionEnv("b2", control_dt=0.01), contact_head=at_100_hz)
    assert env.observation_space["contact"].shape == (4,)
    from pi_gym import make_vec

    with pytest.raises(ValueError, match=r"sampled every 0\.01 s"):
        make_vec("pi_gym/B2-v0", 2, contact_head=at_100_hz)


def test_a_pi_head_of_robots_at_different_rates_is_made_for_one_and_refuses_the_others():
    model, card = load_model("quadrupeds")
    card = replace(card, control_dt={**dict.fromkeys(card.robots, 0.02), "b2": 0.026})
    with pytest.raises(ValueError, match=r"different sample periods .* say which robot it reads, robot= one"):
        ContactHead(model, card)
    b2 = ContactHead(model, card, robot="b2")
    assert b2.control_dt == 0.026 and ContactHead(model, card, robot="go1").control_dt == 0.02
    assert PIObservation(LocomotionEnv("b2", control_dt=0.026), contact_head=b2).reset(seed=0)[0][
        "contact"
    ].shape == (4,)
    # go1 at b2's rate: the rate alone would pass, the robot does not
    with pytest.raises(ValueError, match=r"was made for 'b2' \(that robot's statistics and sample rate\); "
                       r"this env is 'go1'"):  # fmt: skip
        PIObservation(LocomotionEnv("go1", control_dt=0.026), contact_head=b2)


def test_expected_calibration_error_on_hand_made_cases():
    legs = ("L", "R")
    contact = np.array([[1, 0]] * 6 + [[0, 0]] * 4)
    # the left foot is down 6 steps in 10 and always given 0.6: calibrated; the right is never down
    ece = expected_calibration_error(np.tile([0.6, 0.0], (10, 1)), contact, legs)
    assert ece == pytest.approx({"L": 0.0, "R": 0.0, "mean": 0.0}, abs=1e-12)
    # certain and always right; certain and always wrong
    assert expected_calibration_error(contact.astype(float), contact, legs)["mean"] == 0.0
    assert expected_calibration_error(1.0 - contact, contact, legs)["mean"] == pytest.approx(1.0)
    # two bins: 0.9 on 5 steps, 4 contacts (gap 0.1); 0.2 on 5 steps, 2 contacts (gap 0.2): ECE 0.15
    prob = np.array([[0.9]] * 5 + [[0.2]] * 5)
    true = np.array([[1], [1], [1], [1], [0], [1], [1], [0], [0], [0]])
    assert expected_calibration_error(prob, true, ("F",))["F"] == pytest.approx(0.15)
    # one bin pools both: mean 0.55 against 0.6
    assert expected_calibration_error(prob, true, ("F",), bins=1)["F"] == pytest.approx(0.05)
    with pytest.raises(ValueError, match=r"equal shape \(N > 0, 2 legs\), got \(10, 2\) and \(10, 1\)"):
        expected_calibration_error(np.zeros((10, 2)), np.zeros((10, 1)), legs)
    # float32 marginals may overshoot 1 by an ulp: taken as 1
    assert expected_calibration_error(np.full((2, 1), 1.0000001), np.ones((2, 1)), ("F",))["F"] == 0.0
    with pytest.raises(ValueError, match="must lie in"):
        expected_calibration_error(np.full((3, 2), 1.5), np.zeros((3, 2)), legs)


def test_light_cnn_is_a_head_and_exports(tmp_path):
    model, card = load_model("b2-concat")  # a ConcatCNN
    light = LightCNN(18, 20).eval()
    light_card = replace(card, model=ModelSpec(light.kind, light.config))
    head = ContactHead(light, light_card, backend="torch")
    obs = _observations("b2", head, steps=3)
    session = onnxruntime.InferenceSession(head.export_onnx(tmp_path / "light.onnx"))
    np.testing.assert_allclose(session.run(None, obs)[0], head.predict(obs), atol=1e-5)
    assert sum(p.numel() for p in light.parameters()) < sum(p.numel() for p in model.parameters())
    with pytest.raises(ValueError, match="image_size must be a multiple of patch 4, got 18"):
        LightCNN(18, 18)


@pytest.mark.parametrize(
    ("signals", "legs", "grid"),
    [
        (("joint_pos", "foot_vel", "base_ang_vel"), (("LF", (0, 0)), ("RF", (0, 1)), ("LH", (1, 0))), (2, 2)),
        (("base_lin_acc", "joint_vel"), (("R", (0, 1)), ("L", (0, 0))), (1, 2)),
        (("joint_pos",), (("LF", (0, 0)), ("RF", (0, 1)), ("LH", (1, 0)), ("RH", (1, 1))), (2, 2)),
    ],
)
def test_light_cnn_graph_on_whole_images_equals_the_tiled_one(signals, legs, grid):
    # any signals, legs in any cells (an empty cell, legs out of grid order), with or without trunk signals
    from pi_gym.contact.onnx import HeadGraph, PatchHeadGraph, head_graph
    from pi_gym.morphology import Leg, Morphology
    from pi_gym.signals import Layout

    layout = Layout(signals, Morphology("base", tuple(Leg(n, c) for n, c in legs), grid))
    torch.manual_seed(0)
    n_tiles = sum(len(legs) if s.startswith(("joint", "foot")) else 1 for s in signals)
    model = LightCNN(n_tiles, 20, n_classes=2 ** len(legs)).eval()
    images = {
        s: torch.randint(0, 256, (5, 3, *(20 * n for n in layout.shape(s)[:2])), dtype=torch.uint8)
        for s in signals
    }
    with torch.no_grad():
        # a low temperature spreads an untrained model's near-uniform probabilities out
        tiled = HeadGraph(model, layout, 0.05)(*images.values())
        whole = head_graph(model, layout, 0.05)(*images.values())
    assert isinstance(head_graph(model, layout), PatchHeadGraph)
    assert np.ptp(tiled.numpy(), axis=0).max() > 0.05  # random images give different probabilities
    np.testing.assert_allclose(whole.numpy(), tiled.numpy(), atol=1e-5, rtol=0)


def test_a_head_of_raw_windows_reads_the_wrappers_histories_and_exports(tmp_path):
    head = ContactHead.from_pretrained("b2-mlp", backend="torch")
    assert not head.uses_pis and head.inputs == (WINDOW_KEY,) and head.bounds_for(LocomotionEnv("b2")) is None
    # the wrapper feeds it the last 10 samples, the first one repeated after a reset
    env = PIObservation(LocomotionEnv("b2"), contact_head=head, include_proprio=True)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    samples, contacts = [obs["proprio"]] * 10, [obs["contact"]]
    for _ in range(14):
        obs, *_ = env.step(env.action_space.sample())
        samples.append(obs["proprio"])
        contacts.append(obs["contact"])
    windows = np.stack([samples[t : t + 10] for t in range(15)]).astype(np.float32)
    expected = head.predict({WINDOW_KEY: windows})
    np.testing.assert_allclose(np.stack(contacts), expected, atol=1e-6)
    assert np.ptp(expected, axis=0).max() > 0.05
    np.testing.assert_allclose(head.predict({WINDOW_KEY: windows[3]}), expected[3:4], atol=1e-6)
    # its ONNX graph: the window in (float32, any batch), the same probabilities out
    session = onnxruntime.InferenceSession(head.export_onnx(tmp_path / "mlp.onnx"))
    assert [(i.name, i.type, i.shape) for i in session.get_inputs()] == [
        (WINDOW_KEY, "tensor(float)", ["batch", 10, 54])
    ]
    np.testing.assert_allclose(session.run(None, {WINDOW_KEY: windows})[0], expected, atol=1e-4, rtol=0)
    fast = ContactHead.from_pretrained("b2-mlp", backend="onnxruntime")
    np.testing.assert_allclose(fast.predict({WINDOW_KEY: windows}), expected, atol=1e-4, rtol=0)
    # it has no PI bounds: the PIs beside it may use any
    other = PIObservation(LocomotionEnv("b2"), contact_head=head, bounds={"joint_pos": (-3.0, 3.0)})
    assert other.observation_space["contact"].shape == (4,)
    with pytest.raises(ValueError, match="reads raw windows, not PIs"):
        head.bounds("b2")


def test_a_head_of_raw_windows_refuses_a_missing_or_misshapen_window():
    head = ContactHead.from_pretrained("b2-mlp")
    with pytest.raises(ValueError, match=r"reads the raw window \['proprio_window'\]; the observation lacks"):
        head.predict({"joint_pos": np.zeros((3, 40, 40), np.uint8)})
    shape = r"windows \(B, 10, 54\) under 'proprio_window', got shape \(2, 9, 54\)"
    with pytest.raises(ValueError, match=shape):
        head.predict({WINDOW_KEY: np.zeros((2, 9, 54))})
    with pytest.raises(ValueError, match="expects window 10, got 12"):
        PIObservation(LocomotionEnv("b2"), window=12, contact_head=head)
    # go1 has the same signals and legs as b2: only its name tells a raw window of it from one of b2
    with pytest.raises(ValueError, match=r"trained on robots \['b2'\], not 'go1'"):
        PIObservation(LocomotionEnv("go1"), contact_head=head)
    from pi_gym import make_vec

    with pytest.raises(ValueError, match=r"not 'go1'"):
        make_vec("pi_gym/Go1-v0", 2, contact_head=head)
    model, card = load_model("b2-mlp")
    with pytest.raises(ValueError, match=r"takes 54 features per step, but its signals .* give 42"):
        ContactHead(model, replace(card, signals=card.signals[1:]))


@pytest.mark.parametrize("backend", ["torch", "onnxruntime"])
def test_a_pi_head_refuses_images_of_another_dtype_or_shape_and_reads_an_empty_batch(backend):
    head = ContactHead.from_pretrained("b2", backend=backend)
    obs = _observations("b2", head, steps=2)
    with pytest.raises(ValueError, match=r"reads 'joint_pos' as uint8 PIs \(B, 3, 40, 40\), got float32"):
        head.predict({k: v.astype(np.float32) for k, v in obs.items()})  # 0..255 floats read as 0..1 before
    with pytest.raises(
        ValueError, match=r"'joint_pos' as uint8 PIs \(B, 3, 40, 40\), got uint8 \(2, 3, 40, 20\)"
    ):
        head.predict({**obs, "joint_pos": obs["joint_pos"][..., :20]})
    with pytest.raises(ValueError, match=r"reads one batch size, got \{'joint_pos': 1, 'joint_vel': 2"):
        head.predict({**obs, "joint_pos": obs["joint_pos"][:1]})
    assert head.predict({k: v[:0] for k, v in obs.items()}).shape == (0, 4)


def test_contact_probabilities_stay_within_0_and_1():
    logits = torch.randn(100_000, 16, generator=torch.Generator().manual_seed(0)) * 30
    p = contact_probabilities(logits)  # the marginal sums pass 1 by float rounding, unclipped
    assert p.max() <= 1.0 and p.min() >= 0.0
    torch.testing.assert_close(
        contact_probabilities(logits, temperature=2.0), contact_probabilities(logits / 2)
    )


def test_a_bundled_head_s_name_is_the_bundled_head_whatever_folder_shares_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "b2").mkdir()  # e.g. a dataset folder of that name
    assert ContactHead.from_pretrained("b2").card.name == "b2"
    with pytest.raises(ValueError, match=r"b2/card\.json is not a readable model card"):
        ContactHead.from_pretrained("./b2")


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"temperature": 0.0}, r"temperature must be a finite number > 0, got 0\.0"),
        ({"temperature": -1.15}, r"temperature must be a finite number > 0, got -1\.15"),
        ({"control_dt": -0.02}, r"control_dt must be seconds > 0, got -0\.02"),
        ({"control_dt": 0}, r"control_dt must be seconds > 0, got 0$"),
        (
            {"signals": ["joint_pos", "bogus"]},
            r"expected distinct signal names from .*, got \['joint_pos', 'bogus'\]",
        ),
        (
            {"model": {"kind": "light_cnn", "config": {"bogus": 1}}},
            r"its model 'light_cnn' cannot be built: .*bogus",
        ),
    ],
)
def test_a_damaged_card_is_a_one_line_error_naming_its_file(tmp_path, change, match):
    source = Path(str(resources.files("pi_gym") / "contact" / "pretrained" / "b2"))
    shutil.copytree(source, tmp_path / "b2")
    card = tmp_path / "b2" / "card.json"
    card.write_text(json.dumps({**json.loads(card.read_text()), **change}))
    with pytest.raises(ValueError, match=match) as err:
        load_model(tmp_path / "b2")
    assert "card.json" in str(err.value) and "\n" not in str(err.value)
