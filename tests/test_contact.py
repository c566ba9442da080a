"""Contact estimation: metrics on hand-made cases, the models' shapes, training, saved models and heads."""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import replace

import h5py
import numpy as np
import pytest
import torch

from pi_gym import DEFAULT_SIGNALS, PIObservation, make_vec
from pi_gym.bounds import froude_scaled
from pi_gym.cli import main
from pi_gym.contact import (
    MODELS,
    ConcatCNN,
    ContactHead,
    GRFThreshold,
    LinCNN,
    ModelInput,
    TrainConfig,
    WindowMLP,
    contact_metrics,
    contact_probabilities,
    evaluate_model,
    load_model,
    model_inputs,
    pretrained_names,
    train_contact,
    windows,
)
from pi_gym.contact.adaptation import teacher_probabilities, teacher_states
from pi_gym.contact.calibration import calibration_errors
from pi_gym.contact.card import ModelCard, ModelSpec
from pi_gym.contact.evaluate import grouped_logits, predict_split, rescore, rescore_card
from pi_gym.contact.metrics import steps_to_change
from pi_gym.contact.models import predict_logits
from pi_gym.contact.windows import (
    PARTS,
    Selection,
    TrainingData,
    WindowSplit,
    dataset_bounds,
    episode_groups,
    joined,
    keep_gaits,
    load_parts,
    load_splits,
    part_inputs,
    split_inputs,
)
from pi_gym.datasets import CollectConfig, RolloutDataset, collect, pi_tiles, reader, tile_names
from pi_gym.encoding import PIEncoder
from pi_gym.envs import LocomotionEnv
from pi_gym.sources import WINDOW_KEY

# --- metrics -------------------------------------------------------------------------------------------


def test_metrics_of_a_perfect_prediction_are_one():
    m = contact_metrics([0, 15, 9, 6], [0, 15, 9, 6])
    assert m["state_accuracy"] == m["state_macro_f1"] == m["leg_avg_accuracy"] == m["foot_f1_mean"] == 1.0
    assert m["samples"] == 4


def test_metrics_of_one_wrong_foot_by_hand():
    # true: LF+RH (9) twice, all four (15) twice; predicted: the second 9 misses RH (8)
    m = contact_metrics([9, 8, 15, 15], [9, 9, 15, 15])
    assert m["state_accuracy"] == 0.75
    assert m["leg_accuracy"] == {"LF": 1.0, "RF": 1.0, "LH": 1.0, "RH": 0.75}
    assert m["leg_avg_accuracy"] == pytest.approx(0.9375)
    # RH: 3 true positives, 0 false positives, 1 false negative -> F1 = 6 / 7
    assert m["foot_f1"]["RH"] == pytest.approx(6 / 7)
    assert m["foot_f1"]["LF"] == 1.0
    # states 8, 9, 15: F1 of 8 is 0 (a false positive only), of 9 is 2/3, of 15 is 1
    assert m["state_macro_f1"] == pytest.approx((0 + 2 / 3 + 1) / 3)


def test_metrics_foot_never_in_contact_and_never_predicted_counts_as_right():
    m = contact_metrics([0, 0], [0, 0])
    assert m["foot_f1"]["LF"] == 1.0


def test_metrics_refuse_bad_states():
    with pytest.raises(ValueError, match="equal, non-empty"):
        contact_metrics([1, 2], [1])
    with pytest.raises(ValueError, match=r"\[0, 16\)"):
        contact_metrics([16], [1])


def test_steps_to_each_foots_nearest_contact_change_by_hand():
    contact = [[True, False], [True, False], [False, False], [True, False]]  # LF: off after 1, down at 3
    np.testing.assert_array_equal(steps_to_change(contact), [[1.5, np.inf], [0.5, np.inf], [0.5, np.inf],
                                                              [0.5, np.inf]])  # fmt: skip
    with pytest.raises(ValueError, match=r"\(T, n_legs\) bools, got shape \(3,\)"):
        steps_to_change([True, False, True])


# --- models --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("window", [3, 10, 16])
def test_concat_cnn_derives_its_shapes_from_the_window(window):
    model = ConcatCNN(7, 2 * window)
    assert model(torch.zeros(2, 7, 3, 2 * window, 2 * window, dtype=torch.uint8)).shape == (2, 16)


def test_uint8_and_float_inputs_give_the_same_logits():
    model = ConcatCNN(3, 20).eval()
    x = torch.randint(0, 256, (2, 3, 3, 20, 20), dtype=torch.uint8)
    assert torch.allclose(model(x), model(x.float() / 255))


def test_every_model_says_what_it_takes_and_builds_itself_for_its_inputs():
    assert {kind: m.input_kind for kind, m in MODELS.items()} == {
        "concat_cnn": ModelInput.PI_TILES, "light_cnn": ModelInput.PI_TILES,
        "lin_cnn": ModelInput.RAW_WINDOWS, "mlp": ModelInput.RAW_WINDOWS,
    }  # fmt: skip
    assert GRFThreshold.input_kind is ModelInput.FOOT_FORCE
    assert ConcatCNN.for_inputs(torch.zeros(2, 7, 3, 24, 24, dtype=torch.uint8), 12).config["n_images"] == 7
    windows = torch.randn(50, 10, 6) * 3 + 2
    mlp = MODELS["mlp"].for_inputs(windows, 10)
    assert mlp.config["n_features"] == 6 and torch.allclose(
        mlp.mean, windows.reshape(-1, 6).mean(0), atol=1e-5
    )
    with pytest.raises(ValueError, match=r"a contact head takes PIs or raw windows: .* got 'grf'"):
        ContactHead(GRFThreshold(), replace(load_model("b2")[1], model=ModelSpec("grf", {})))


def test_the_old_train_module_still_imports_each_of_its_names_from_its_new_home():
    from pi_gym.contact import adaptation, evaluate, fit, head, models, recipe, train, windows

    homes = (adaptation, evaluate, fit, head, models, recipe, windows)
    imported = {"TrainConfig", "train_contact", "evaluate_model", "teacher_states", "load_splits", "fit"}
    assert imported <= set(train.__all__)
    for name in train.__all__:
        assert any(getattr(home, name, None) is getattr(train, name) for home in homes), name


def test_baselines_shapes():
    assert LinCNN(54, 150)(torch.randn(3, 150, 54)).shape == (3, 16)
    assert WindowMLP(54, 10)(torch.randn(3, 10, 54)).shape == (3, 16)


def test_contact_probabilities_are_the_marginals_of_the_states():
    logits = torch.log(torch.tensor([[0.0] * 9 + [0.5] + [0.0] * 5 + [0.5]]) + 1e-30)
    # half on state 9 (LF, RH), half on 15 (all): LF and RH always, RF and LH half the time
    assert torch.allclose(contact_probabilities(logits), torch.tensor([[1.0, 0.5, 0.5, 1.0]]), atol=1e-6)


def test_tiles_cut_each_leg_from_its_grid_cell():
    env = PIObservation(LocomotionEnv("go1"))
    obs, _ = env.reset(seed=0)
    tiles = pi_tiles(obs, env.layout)
    names = tile_names(env.layout)
    assert tiles.shape == (18, 3, 20, 20) and len(names) == 18
    assert names[:5] == ["joint_pos/LF", "joint_pos/RF", "joint_pos/LH", "joint_pos/RH", "joint_vel/LF"]
    assert np.array_equal(tiles[names.index("joint_pos/RH")], obs["joint_pos"][:, 20:, 20:])
    assert np.array_equal(tiles[names.index("foot_vel/RF")], obs["foot_vel"][:, :20, 20:])
    assert np.array_equal(tiles[-1], obs["base_lin_acc"])
    env.close()


# --- data, training and saved models -------------------------------------------------------------------


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("contact") / "go1"
    config = CollectConfig(
        "go1", gaits=("trot", "crawl"), frictions=(1.0, 0.2), samples=3000, out=str(out),
        episodes_per_shard=4, seconds=4.0, controller="reference",
    )  # fmt: skip
    collect(config, progress=False)
    return out


@pytest.fixture(scope="module")
def trained(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("model") / "go1-head"
    config = TrainConfig(data=(str(data_dir),), epochs=2, batch_size=64, lr=1e-3, name="go1-test")
    card = train_contact(config, out, progress=False, log=lambda _: None)
    return out, card


def test_windows_of_every_model_share_labels(data_dir):
    pi = RolloutDataset(data_dir, 10, DEFAULT_SIGNALS)
    raw = RolloutDataset(data_dir, 150)
    bounds = dataset_bounds(pi)
    x_pi, c_pi = pi.pi_windows(bounds, first=149, stride=7)
    x_raw, c_raw = raw.raw_windows(first=149, stride=7)
    assert x_pi.shape[1:] == (18, 3, 20, 20) and x_raw.shape[1:] == (150, 90)
    assert len(x_pi) == len(x_raw) and np.array_equal(c_pi, c_raw)
    # the PI window ending at step t holds steps t-9..t: the same as the last 10 steps of the raw window
    x_short, _ = RolloutDataset(data_dir, 10).raw_windows(first=149, stride=7)
    assert np.array_equal(x_short, x_raw[:, -10:])
    with pytest.raises(ValueError, match=r"first >= 0 .* got first=-1"):
        raw.raw_windows(first=-1)


def test_jittered_windows_see_every_phase_of_a_gait_whose_period_divides_the_stride(data_dir):
    ds = RolloutDataset(data_dir, 10)
    regular, ends = ds.window_ends(1000, 9, 20), ds.jittered(0).window_ends(1000, 9, 20)
    assert set(regular % 20) == {9}  # a 20-step gait cycle: every regular window at one phase
    assert np.array_equal((ends - 9) // 20, np.arange(len(ends))) and len(ends) in (49, 50)
    assert len(set(ends % 20)) > 10  # one window per stride, at phases all over the cycle
    # the same seed places the same windows, and an episode cut shorter keeps the first of them
    assert np.array_equal(ds.jittered(0).window_ends(1000, 9, 20), ends)
    assert np.array_equal(ds.jittered(0).window_ends(150, 9, 20), ends[ends < 150])
    assert not np.array_equal(ds.jittered(1).window_ends(1000, 9, 20), ends)
    assert np.array_equal(ds.jittered(None).window_ends(1000, 9, 20), regular)
    assert list(ds.jittered(0).window_ends(1000, 9, 20, reset_steps=3)[:4]) == [0, 1, 2, ends[0]]
    assert np.array_equal(ds.jittered(0).window_ends(50, 9, 1), np.arange(9, 50))  # stride 1: every step
    # every view of a jittered dataset is jittered alike
    jittered = ds.jittered(0)
    views = (
        jittered.subset([0]),
        jittered.split((0.5, 0.5))[0],
        jittered.reading(clean=True),
        jittered.windowed(12),
    )
    assert all(v.jitter == 0 for v in views) and jittered.join(jittered).jitter == 0
    with pytest.raises(ValueError, match=r"field, jitter .* read the same way"):
        jittered.join(ds)  # windows placed two ways
    with pytest.raises(ValueError, match=r"jitter is a seed >= 0 \(or None: no jitter\), got -1"):
        ds.jittered(-1)


def test_a_model_trained_on_jittered_windows_is_scored_on_them_again(data_dir, tmp_path):
    config = TrainConfig(
        data=(str(data_dir),), model="mlp", stride=5, eval_stride=5, epochs=1, lr=1e-3, name="j"
    ).adapted(jitter=3)
    card = train_contact(config, tmp_path / "j", progress=False, log=lambda _: None)
    assert card.training.config.adaptation.jitter == 3
    predicted, states, test = predict_split(tmp_path / "j", Selection(data_dir, "test"))
    assert contact_metrics(predicted, states) == card.metrics["test"]
    assert test.jitter == 3 and len(states) == sum(
        len(test.window_ends(e.steps, 9, 5)) for e in test.episodes
    )
    # reset windows taken three times in training and validation, once in the test split
    weighted = replace(config, reset_steps=2).adapted(reset_weight=3)
    again = train_contact(weighted, tmp_path / "w", progress=False, log=lambda _: None)
    train = load_splits(data_dir, 10, DEFAULT_SIGNALS, None, config.split, 0, 3)["train"]
    once = sum(len(train.window_ends(e.steps, 9, 5, 2)) for e in train.episodes)
    assert again.training.train_windows == once + 2 * 2 * len(train.episodes)
    assert again.metrics["test"]["samples"] == len(states) + 2 * len(test.episodes)
    for bad, match in (
        ({"jitter": -2}, r"jitter is a seed >= 0"),
        ({"reset_weight": 2}, r"reset_weight > 1 .* needs reset_steps; got reset_weight=2, reset_steps=0"),
        ({"reset_weight": 0}, r"reset_weight takes each reset window that many times, >= 1"),
    ):
        with pytest.raises(ValueError, match=match):
            replace(config, reset_steps=0).adapted(**bad)


def test_windows_from_the_first_step_are_the_pictures_a_wrapper_shows_after_a_reset(data_dir):
    ds = RolloutDataset(data_dir, 10, DEFAULT_SIGNALS)
    bounds = dataset_bounds(ds)
    x, contact = ds.episode(0)
    assert list(ds.window_ends(len(x), stride=10, reset_steps=3)) == [0, 1, 2, *range(9, len(x), 10)]
    tiles, labels = ds.subset([0]).pi_windows(bounds, first=0, stride=1)
    # the streaming encoder as every PI wrapper drives it: reset on the first sample, then one push a step
    encoder = PIEncoder(bounds.groups(ds.layout), 10, 1)
    streamed = [encoder.reset(x[:1])] + [encoder.push(x[t : t + 1]) for t in range(1, 15)]
    for t, images in enumerate(streamed):
        assert np.array_equal(tiles[t], pi_tiles(images, ds.layout)[0]), t
    assert len(tiles) == len(x) and np.array_equal(labels, contact)
    # a padded window holds the first sample in the slots before it
    raw, _ = ds.subset([0]).raw_windows(first=0, stride=1)
    assert np.array_equal(raw[2], np.concatenate([np.repeat(x[:1], 7, 0), x[:3]]).astype(np.float32))
    # and the encoder's own windows, what a head of raw windows reads in a wrapper, are those windows
    encoder.reset(x[:1])
    for t in range(12):
        if t:
            encoder.push(x[t : t + 1])
        assert np.array_equal(encoder.windows()[0].astype(np.float32), raw[t]), t


def test_training_writes_weights_card_logs_and_test_metrics(trained):
    out, card = trained
    assert {"model.safetensors", "card.json", "metrics.csv", "tensorboard"} <= {p.name for p in out.iterdir()}
    rows = (out / "metrics.csv").read_text().splitlines()
    assert rows[0].startswith("epoch,train_loss,val_loss") and len(rows) == 3
    test = card.metrics["test"]
    assert set(test) == {
        "state_accuracy", "state_macro_f1", "leg_accuracy", "leg_avg_accuracy", "foot_f1", "foot_f1_mean",
        "samples",
    }  # fmt: skip
    # two epochs on a tiny dataset: better than always predicting "no foot down"
    assert test["leg_avg_accuracy"] > 0.6
    assert card.robots == ("go1",) and card.window == 10 and "go1" in card.bounds
    assert card.control_dt == 0.02 and 0.5 <= card.temperature <= 3.0
    assert set(card.calibration["ece_at_temperature"]) == {"LF", "RF", "LH", "RH", "mean"}
    # the card saved is the card returned, and its file is every entry of the schema
    assert ModelCard.from_json(out / "card.json") == card
    assert json.loads((out / "card.json").read_text()) == card.to_dict()


def test_training_is_repeatable_with_a_seed(data_dir, trained, tmp_path):
    _, card = trained
    config = TrainConfig(data=(str(data_dir),), epochs=2, batch_size=64, lr=1e-3, name="go1-test")
    again = train_contact(config, tmp_path / "again", progress=False, log=lambda _: None)
    assert again.metrics == card.metrics


def test_evaluation_reproduces_the_test_metrics_of_training(trained, data_dir):
    out, card = trained
    assert evaluate_model(out, data_dir, "test") == card.metrics["test"]
    own = card.bounds["go1"]
    assert evaluate_model(out, data_dir, "test", bounds=own) == card.metrics["test"]
    # bounds given are the ones encoded: a go1 carried to twice its size sees other images
    assert evaluate_model(out, data_dir, "test", bounds=froude_scaled(own, 2.0)) != card.metrics["test"]
    # what it scores: one state per window
    predicted, states, test = predict_split(
        out, Selection(data_dir, "test")
    )  # what it scores, one state per window
    assert contact_metrics(predicted, states) == card.metrics["test"]
    run = card.training.config
    windows = sum(len(test.window_ends(e.steps, run.first, run.eval_stride)) for e in test.episodes)
    assert len(predicted) == len(states) == windows


def test_eval_contact_scores_every_step_and_says_how_many_samples(trained, data_dir, capsys):
    out, card = trained
    main(["eval-contact", "--model", str(out), "--data", str(data_dir), "--json"])
    said = capsys.readouterr()
    metrics = json.loads(said.out.strip().splitlines()[-1])
    _, states, test = predict_split(out, Selection(data_dir, "test", stride=1), log=lambda _: None)
    first = card.training.config.first
    assert (
        metrics["samples"]
        == len(states)
        == sum(len(test.window_ends(e.steps, first, 1)) for e in test.episodes)
    )
    assert f"scored {len(states)} samples of {len(test.episodes)} test episodes" in said.err
    main(["eval-contact", "--model", str(out), "--data", str(data_dir), "--json", "--stride", "3"])
    strided = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert strided["samples"] == sum(len(test.window_ends(e.steps, first, 3)) for e in test.episodes)


def test_a_test_split_scored_by_groups_of_episodes_is_scored_as_all_its_windows_at_once(
    trained, data_dir, monkeypatch
):
    out, card = trained
    model, _ = load_model(out)
    data = TrainingData.load(card.training.config)
    x, states = data.labelled("test")  # every window at once
    whole = predict_logits(model, torch.from_numpy(x), 64)
    assert card.metrics["test"] == contact_metrics(whole.argmax(1).numpy(), states)
    legs = [leg.name for leg in card.morphology.legs]
    errors = calibration_errors(whole, torch.from_numpy(states), card.temperature, legs)
    assert card.calibration == {"fitted_on": "val", **errors}
    # groups of whole episodes, in order, of at most the windows asked (an episode of more alone)
    test = data.dirs[0]["test"]
    n, total = len(test.episodes), sum(len(test.window_ends(e.steps)) for e in test.episodes)
    for limit, sizes in ((1, [1] * n), (total - 1, [n - 1, 1]), (total, [n])):
        groups = list(episode_groups(test, None, 1, windows=limit))
        assert [len(g.episodes) for g in groups] == sizes
        assert [e for g in groups for e in g.episodes] == test.episodes
    # read a group at a time, in batches run on across the groups' ends: the same logits, bit for bit
    monkeypatch.setattr(windows, "GROUP_WINDOWS", 50)
    groups = list(data.grouped(data.parts("test"), "test"))
    assert len(groups) == len(test.episodes) > 1
    assert all(np.array_equal(a, b) for a, b in zip(joined(groups), (x, states), strict=True))
    logits, grouped_states = grouped_logits(model, groups, batch_size=64)
    assert torch.equal(logits, whole) and np.array_equal(grouped_states, states)
    # as eval-contact and training score them
    assert evaluate_model(out, data_dir, log=lambda _: None) == card.metrics["test"]
    again = train_contact(card.training.config, out.parent / "grouped", progress=False, log=lambda _: None)
    assert again.metrics == card.metrics and again.calibration == card.calibration
    with pytest.raises(ValueError, match="no window to score"):
        grouped_logits(model, [])


@pytest.fixture(scope="module")
def strided_and_every_step(data_dir, unlabelled_dir, tmp_path_factory):
    """A PI head of two robots' directories, its card scored every 5 steps and, by default, every step."""
    config = TrainConfig(data=(str(data_dir), str(unlabelled_dir)), model="light_cnn", stride=5, epochs=1,
                         lr=1e-3)  # fmt: skip
    out = tmp_path_factory.mktemp("model")
    return {
        name: (out / name, train_contact(run, out / name, progress=False, log=lambda _: None))
        for name, run in (("strided", replace(config, eval_stride=5)), ("every", config))
    }


def test_a_training_scores_its_test_split_at_every_step_by_default(strided_and_every_step):
    (_, strided), (out, every) = strided_and_every_step["strided"], strided_and_every_step["every"]
    run = every.training.config
    assert run.eval_stride == 1 and "--eval-stride" not in every.training.command
    assert "--eval-stride 5" in strided.training.command
    tests = [load_splits(d, 10, DEFAULT_SIGNALS, None, run.split, 0)["test"] for d in run.data]
    for card, stride in ((every, 1), (strided, 5)):
        windows_scored = sum(len(t.window_ends(e.steps, None, stride)) for t in tests for e in t.episodes)
        assert card.metrics["test"]["samples"] == windows_scored
    # the same model: the test stride changes what is scored, not what is trained
    assert every.training.best_val_loss == strided.training.best_val_loss
    assert every.temperature == strided.temperature
    # eval-contact scores a directory's test split at the card's stride by default
    assert evaluate_model(out, run.data[1], log=lambda _: None)["samples"] == sum(
        len(tests[1].window_ends(e.steps)) for e in tests[1].episodes
    )
    for bad in (0, None):  # None stood for stride once: a stride is given as itself
        with pytest.raises(
            ValueError, match=rf"eval_stride is the steps between test windows, >= 1 .* got {bad}"
        ):
            replace(run, eval_stride=bad)


def test_rescoring_a_card_scores_its_own_test_split_of_each_directory_at_every_step(strided_and_every_step):
    (out, strided), (_, every) = strided_and_every_step["strided"], strided_and_every_step["every"]
    said = []
    metrics = rescore(out, log=said.append)
    run = strided.training.config
    episodes = sum(
        len(load_splits(d, 10, DEFAULT_SIGNALS, None, run.split, 0)["test"].episodes) for d in run.data
    )
    # what the card's training scores at every step, the default: its test windows of both directories
    by_data = metrics.pop("by_data")
    assert metrics == {**every.metrics["test"], "episodes": episodes, "stride": 1}
    # and each directory alone, as eval-contact scores it at every step
    for d in run.data:
        assert by_data[str(d)] == {
            **evaluate_model(out, d, stride=1, log=lambda _: None),
            "episodes": len(load_splits(d, 10, DEFAULT_SIGNALS, None, run.split, 0)["test"].episodes),
        }
    assert sum(m["samples"] for m in by_data.values()) == metrics["samples"]
    assert metrics["samples"] > strided.metrics["test"]["samples"]
    assert said[-1] == f"scored {metrics['samples']} samples of {episodes} test episodes of 2 directories"


def test_rescoring_writes_the_card_s_every_step_metrics_and_drops_its_strided_parts(
    strided_and_every_step, tmp_path
):
    out = tmp_path / "head"
    shutil.copytree(strided_and_every_step["strided"][0], out)
    card = json.loads((out / "card.json").read_text())
    card["metrics"]["test_by_robot"] = {"go1": card["metrics"]["test"]}  # a strided part, as older cards hold
    card["metrics"]["agreement"] = {"per_foot_agreement": 0.97}
    (out / "card.json").write_text(json.dumps(card))
    code = {"commit": "0" * 40, "dirty": False}  # of the command's start
    rows = rescore_card(out, "python benchmarks/contact_head.py --rescore", code, log=lambda _: None)
    rescored = ModelCard.from_json(out / "card.json")
    assert rows["strided"] == card["metrics"]["test"] and rows["every_step"] == rescored.metrics["test"]
    test = rescored.metrics["test"]
    assert test["command"] == "python benchmarks/contact_head.py --rescore" and test["code"] == code
    assert test["stride"] == 1
    assert {k: v for k, v in test.items() if k not in ("command", "code")} == rescore(out, log=lambda _: None)
    assert set(rescored.metrics) == {"test", "agreement"} and rescored.training.config.eval_stride == 1


def test_eval_contact_on_an_empty_split_names_it_and_the_way_out(trained, tmp_path, capsys):
    out, _ = trained
    small = tmp_path / "small"
    collect(
        CollectConfig("go1", samples=100, seconds=1.0, out=str(small), controller="reference"), progress=False
    )
    with pytest.raises(SystemExit) as exit_:
        main(["eval-contact", "--model", str(out), "--data", str(small)])
    assert exit_.value.code == 2
    assert re.search(r"the test split \(.*\) holds none of its \d episodes; score them all with --split all",
                     capsys.readouterr().err)  # fmt: skip
    main(["eval-contact", "--model", str(out), "--data", str(small), "--split", "all", "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["samples"] > 0


def test_eval_contact_on_a_friction_the_data_lacks_names_the_filter_and_the_values(trained, data_dir, capsys):
    out, _ = trained
    with pytest.raises(SystemExit) as exit_:
        main(["eval-contact", "--model", str(out), "--data", str(data_dir), "--friction", "0.5"])
    assert exit_.value.code == 2
    assert re.search(
        r"pi-gym: error: .*no episode matches friction in \(0\.5,\): .* have friction 0\.2, 1\.0",
        capsys.readouterr().err,
    )


def test_split_by_episode_shares_no_episode(data_dir):
    parts = RolloutDataset(data_dir, 10).split((0.7, 0.15, 0.15), seed=0)
    keys = [{(e.shard, e.key) for e in p.episodes} for p in parts]
    assert not (keys[0] & keys[1]) and not (keys[0] & keys[2]) and not (keys[1] & keys[2])


def test_split_by_window_pools_the_windows_of_every_episode_and_cuts_them_at_random(data_dir):
    config = TrainConfig(data=(str(data_dir),), model="mlp", split_by="window", first=0)
    parts, split = load_parts(data_dir, 10, DEFAULT_SIGNALS, config)
    ds = parts["train"]
    assert all(p.episodes == ds.episodes for p in parts.values())  # each part: every episode, some windows
    owned = {part: split.keep(ds, part, 0, 1) for part in PARTS}  # of the windows of every step, in order
    steps = sum(e.steps for e in ds.episodes)
    assert np.array_equal(sum(o.astype(int) for o in owned.values()), np.ones(steps))  # each window once
    for part, fraction in zip(PARTS, config.split, strict=True):
        assert abs(owned[part].sum() - fraction * steps) <= 1
    episode = np.repeat(np.arange(len(ds.episodes)), [e.steps for e in ds.episodes])
    shared = set(episode[owned["train"]]) & set(episode[owned["val"]]) & set(episode[owned["test"]])
    assert len(shared) == len(ds.episodes)  # every episode has windows in all three parts
    assert (owned["test"][1:] & owned["train"][:-1]).mean() > 0.05  # a test window, its neighbour trains
    again, other = (WindowSplit.draw(ds, config.split, seed) for seed in (0, 1))
    assert all(np.array_equal(again.owners[k], v) for k, v in split.owners.items())
    assert not all(np.array_equal(other.owners[k], v) for k, v in split.owners.items())
    # a run's windows of a part are those it owns: every step once, here (first 0, stride 1)
    data = TrainingData.load(config)
    assert [len(data.labelled(part)[1]) for part in PARTS] == [o.sum() for o in owned.values()]
    # by episode, as before: whole episodes, the parts of load_splits
    by_episode, none = load_parts(data_dir, 10, DEFAULT_SIGNALS, replace(config, split_by="episode"))
    assert none is None and TrainingData.load(replace(config, split_by="episode")).window_split is None
    episodes = load_splits(data_dir, 10, DEFAULT_SIGNALS, None, config.split, 0)
    assert {k: p.episodes for k, p in by_episode.items()} == {k: p.episodes for k, p in episodes.items()}
    with pytest.raises(ValueError, match=r"^split_by must be one of \('episode', 'window'\), got 'step'$"):
        replace(config, split_by="step")
    with pytest.raises(ValueError, match=r"^split_by='window' splits labelled data only; unlabelled .*"):
        config.adapted(unlabelled=("data/go2",), teacher=("runs/teacher",))
    with pytest.raises(ValueError, match=r"split by window is scored on windows of its gaits \['trot'\]"):
        load_parts(data_dir, 10, DEFAULT_SIGNALS, replace(config, gaits=("trot",)), gaits=("crawl",))


def test_a_part_split_by_window_builds_only_the_windows_it_owns_and_equals_them_masked(data_dir, monkeypatch):
    config = TrainConfig(data=(str(data_dir),), model="light_cnn", split_by="window", first=0)
    parts, split = load_parts(data_dir, 10, DEFAULT_SIGNALS, config)
    ds = parts["test"]
    bounds = dataset_bounds(ds, 10)
    x, states = model_inputs(ModelInput.PI_TILES, ds, bounds, 3, 2, 4)
    keep = split.keep(ds, "test", 3, 2, 4)
    encoded = []
    encode = reader._encode_windows
    monkeypatch.setattr(reader, "_encode_windows", lambda g, w: encoded.append(len(w)) or encode(g, w))
    owned = part_inputs(ModelInput.PI_TILES, ds, bounds, 3, 2, 4, split=split, part="test")
    np.testing.assert_array_equal(owned[0], x[keep])
    np.testing.assert_array_equal(owned[1], states[keep])
    assert 0 < keep.sum() < len(keep) / 2 and sum(encoded) == keep.sum()  # none of the others
    none = WindowSplit({k: np.zeros_like(v) for k, v in split.owners.items()})  # every step in train
    tiles, empty = part_inputs(ModelInput.PI_TILES, ds, bounds, 3, 2, 4, split=none, part="test")
    assert tiles.shape == (0, *x.shape[1:]) and tiles.dtype == np.uint8 and empty.shape == (0,)
    raw, _ = part_inputs(ModelInput.RAW_WINDOWS, ds, None, 3, 2, 4, split=none, part="test")
    assert raw.shape[0] == 0 and raw.dtype == np.float32


def test_a_model_split_by_window_is_scored_on_the_windows_of_its_own_test_split(
    data_dir, tmp_path, capsys, monkeypatch
):
    config = TrainConfig(data=(str(data_dir),), model="mlp", split_by="window", stride=5, epochs=1, lr=1e-3)
    card = train_contact(config, tmp_path / "w", progress=False, log=lambda _: None)
    assert card.training.config.split_by == "window" and "--split-by window" in card.training.command
    parts, split = load_parts(data_dir, 10, DEFAULT_SIGNALS, config)
    assert card.metrics["test"]["samples"] == split.keep(parts["test"], "test", None, 1).sum()  # every step
    monkeypatch.setattr(windows, "GROUP_WINDOWS", 50)  # scored a few episodes at a time, as all at once
    assert evaluate_model(tmp_path / "w", data_dir, "test", log=lambda _: None) == card.metrics["test"]
    main(["eval-contact", "--model", str(tmp_path / "w"), "--data", str(data_dir), "--json"])  # every step
    metrics = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert metrics["samples"] == split.keep(parts["test"], "test", None, 1).sum()
    trot = evaluate_model(tmp_path / "w", data_dir, "test", gaits=("trot",), log=lambda _: None, stride=1)
    trotting = keep_gaits(parts["test"], ("trot",), data_dir)
    assert trot["samples"] == split.keep(trotting, "test", None, 1).sum()  # the same windows, of one gait


def test_grf_threshold_separates_stance_from_swing(data_dir):
    ds = RolloutDataset(data_dir, 10, ("foot_force",))
    forces, states = model_inputs(GRFThreshold.input_kind, ds, None, None, 1)
    model = GRFThreshold().fit(forces, states)
    assert contact_metrics(model.predict(forces), states)["leg_avg_accuracy"] > 0.9


def test_head_predicts_per_foot_probabilities_and_feeds_the_wrappers(trained):
    out, _ = trained
    head = ContactHead.from_pretrained(out)
    env = PIObservation(LocomotionEnv("go1"), contact_head=head)
    assert env.observation_space["contact"].shape == (4,)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    assert obs["contact"].shape == (4,) and obs["contact"].dtype == np.float32
    assert ((obs["contact"] >= 0) & (obs["contact"] <= 1)).all()
    assert np.allclose(obs["contact"], head.predict(obs)[0])
    assert env.observation_space.contains(obs)
    env.close()
    venv = make_vec("pi_gym/Go1-v0", 2, contact_head=head)
    obs, _ = venv.reset(seed=0)
    obs, *_ = venv.step(venv.action_space.sample())
    assert obs["contact"].shape == (2, 4)
    venv.close()


def test_head_refuses_other_bounds_window_or_robot(trained):
    out, _ = trained
    head = ContactHead.from_pretrained(out)
    with pytest.raises(ValueError, match="not those the contact head"):
        PIObservation(LocomotionEnv("go1"), contact_head=head, bounds={"joint_pos": (-1, 1)})
    with pytest.raises(ValueError, match="expects window 10, got 12"):
        PIObservation(LocomotionEnv("go1"), window=12, contact_head=head)
    with pytest.raises(ValueError, match="trained on robots \\['go1'\\], not 'b2'"):
        PIObservation(LocomotionEnv("b2"), contact_head=head)


def test_corrupt_truncated_or_mismatched_files_give_clear_errors(trained, tmp_path):
    out, _ = trained
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    weights = (bad / "model.safetensors").read_bytes()
    (bad / "model.safetensors").write_bytes(weights[: len(weights) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        load_model(bad)
    (bad / "model.safetensors").write_bytes(b"\x80\x04not a safetensors file")  # a pickle header
    with pytest.raises(ValueError, match="corrupt or truncated"):
        load_model(bad)
    shutil.copy(out / "model.safetensors", bad / "model.safetensors")
    card = json.loads((bad / "card.json").read_text())
    card["model"]["config"]["hidden"] = 64
    (bad / "card.json").write_text(json.dumps(card))
    with pytest.raises(ValueError, match="does not fit the model"):
        load_model(bad)
    card["encoding_version"] = 0
    (bad / "card.json").write_text(json.dumps(card))
    with pytest.raises(ValueError, match="encoding version 0"):
        load_model(bad)
    with pytest.raises(ValueError, match="neither a saved model directory nor a bundled head"):
        load_model("no-such-head")


@pytest.mark.parametrize("name", pretrained_names())
def test_bundled_heads_load_and_match_their_robots(name):
    card = load_model(name)[1]
    # each card's test metrics are of every step (strided steps can fall at one phase of a gait)
    assert card.training.config.eval_stride == 1 and card.metrics["test"].get("stride", 1) == 1
    for robot in card.robots:
        # by its name, so that a head normalized per robot (quadrupeds-mlp) is made for the env's robot
        env = PIObservation(LocomotionEnv(robot), contact_head=name)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        env.close()


# the PI and raw-window B2 heads, and the all-robot raw-window head on a small and a mid-sized robot
ROBOT_HEADS = [("b2", "b2"), ("b2-mlp", "b2"), ("quadrupeds-mlp", "go1"), ("quadrupeds-mlp", "mini_cheetah")]


@pytest.mark.parametrize(("name", "robot"), ROBOT_HEADS)
def test_bundled_heads_find_the_feet_of_a_trotting_robot(name, robot):
    from pi_gym.envs.gaits import GaitController
    from pi_gym.signals import DEFAULT_NOISE

    base = LocomotionEnv(robot, command=(0.5, 0.0, 0.0), noise=DEFAULT_NOISE, action_scale=1.0)
    env = PIObservation(base, contact_head=name)
    env.reset(seed=0)
    controller = GaitController(base, "trot")
    estimate, truth = [], []
    for _ in range(250):
        obs, _, terminated, _, info = env.step(controller.action())
        estimate.append(obs["contact"] > 0.5)
        truth.append(info["contact"])
        assert not terminated
    # the head was never shown this episode; a trot on flat ground is its easiest case
    assert (np.array(estimate)[20:] == np.array(truth)[20:]).mean() > 0.85
    env.close()


@pytest.mark.parametrize(("name", "robot"), ROBOT_HEADS)
def test_bundled_heads_are_right_from_the_first_steps_of_a_standing_robot(name, robot):
    # right after a reset the history is one repeated sample: the heads were trained on such windows, and on
    # clean signals as well as noisy ones (this env has no sensor noise)
    env = PIObservation(LocomotionEnv(robot), contact_head=name)
    obs, info = env.reset(seed=3)
    estimate, truth = [obs["contact"]], [info["contact"]]
    for _ in range(30):
        obs, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        estimate.append(obs["contact"])
        truth.append(info["contact"])
        assert not terminated
    estimate, truth = np.array(estimate), np.array(truth)
    # the simulator: the robot drops onto its feet in two steps, then stands on all four
    assert not truth[0].all() and truth[2:].all()
    assert (estimate[2:] > 0.5).all(), estimate[2:].min(axis=0)  # the old b2 head gave 0.23 at step 2
    assert ((estimate > 0.5) == truth).mean() > 0.94
    env.close()


def test_train_contact_command_trains_a_baseline_and_prints_its_metrics(data_dir, tmp_path, capsys):
    out = tmp_path / "mlp"
    main(["train-contact", "--data", str(data_dir), "--model", "mlp", "--epochs", "1", "--out", str(out),
          "--gait", "trot", "--no-progress"])  # fmt: skip
    metrics = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    card = ModelCard.from_json(out / "card.json")
    assert card.model.kind == "mlp" and card.training.config.gaits == ("trot",)
    assert metrics == card.metrics["test"] and metrics["samples"] > 0
    with pytest.raises(SystemExit):
        main(["train-contact", "--data", str(data_dir), "--model", "transformer", "--out", str(out)])


def test_windows_that_lead_their_labels_end_later_and_label_the_same_steps(data_dir):
    one = RolloutDataset(data_dir, 10).subset([0])
    x, contact = one.episode(0)
    windows, labels = one.raw_windows(first=9, stride=5, lead=3)
    steps = np.arange(9, len(x) - 3, 5)  # the steps lead 0 labels, but the last 3 of the episode
    assert np.array_equal(labels, contact[steps])
    assert np.array_equal(one.labelled_steps(len(x), 9, 5, lead=3), steps)
    assert list(one.labelled_steps(13, stride=10, reset_steps=2, lead=4)) == [0, 1]  # not 9: 9 + 4 > 12
    for window, t in zip(windows, steps, strict=True):  # each window ends 3 steps after its label's step
        assert np.array_equal(window, x[t - 6 : t + 4].astype(np.float32))
    with pytest.raises(ValueError, match="after its labelled step, >= 0; got -1"):
        one.raw_windows(lead=-1)


@pytest.fixture(scope="module")
def unlabelled_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("contact") / "go2"
    config = CollectConfig(
        "go2", gaits=("trot",), frictions=(1.0,), samples=1500, out=str(out), episodes_per_shard=4,
        seconds=4.0, controller="reference", seed=7,
    )  # fmt: skip
    collect(config, progress=False)
    return out


def test_a_teacher_of_later_samples_labels_a_new_robot_without_reading_its_contacts(
    data_dir, unlabelled_dir, tmp_path
):
    teacher = tmp_path / "teacher"
    config = TrainConfig(data=(str(data_dir),), model="mlp", window=12, epochs=1, lr=1e-3).adapted(lead=2)
    card = train_contact(config, teacher, progress=False, log=lambda _: None)
    assert card.training.config.adaptation.lead == 2
    with pytest.raises(ValueError, match="offline labeller"):
        ContactHead.from_pretrained(teacher)
    new = RolloutDataset(unlabelled_dir, 10)
    states, labelled = teacher_states(teacher, new, None, 3, log=lambda _: None)
    x, _ = model_inputs(ModelInput.RAW_WINDOWS, new, None, None, 3)
    # every window of the 10-step model is there; the teacher labels all but each episode's last 2 steps
    ends = [(new.window_ends(e.steps, None, 3), e.steps) for e in new.episodes]
    assert np.array_equal(labelled, np.concatenate([t < steps - 2 for t, steps in ends]))
    assert len(labelled) == len(x) and labelled.sum() == len(states) < len(x)
    # for a student that sees as many later samples, every window is labelled, the same steps the same way
    same, every = teacher_states(teacher, new, None, 3, log=lambda _: None, lead=2)
    assert every.all() and len(every) == len(
        model_inputs(ModelInput.RAW_WINDOWS, new, None, None, 3, lead=2)[0]
    )
    assert np.array_equal(same, states)
    # and for one that sees more, the steps it labels, fewer
    fewer, every = teacher_states(teacher, new, None, 3, log=lambda _: None, lead=5)
    assert every.all() and len(fewer) == len(
        model_inputs(ModelInput.RAW_WINDOWS, new, None, None, 3, lead=5)[0]
    )
    assert len(fewer) < len(states)
    # the same with every foot's contacts flipped in the files: the teacher reads no contact
    flipped = tmp_path / "flipped"
    shutil.copytree(unlabelled_dir, flipped)
    for shard in flipped.glob("shard-*.h5"):
        with h5py.File(shard, "r+") as f:
            for episode in f["episodes"].values():
                episode["contact"][...] = ~episode["contact"][...]
    again, _ = teacher_states(teacher, RolloutDataset(flipped, 10), None, 3, log=lambda _: None)
    assert np.array_equal(again, states)


def test_teachers_vote_by_their_mean_probabilities_on_the_windows_all_of_them_label(
    data_dir, unlabelled_dir, tmp_path
):
    config = TrainConfig(data=(str(data_dir),), model="mlp", epochs=1, lr=1e-3).adapted(lead=2)
    one, other = tmp_path / "one", tmp_path / "other"
    train_contact(config, one, progress=False, log=lambda _: None)
    train_contact(replace(config, seed=1).adapted(lead=8), other, progress=False, log=lambda _: None)
    new, quiet = RolloutDataset(unlabelled_dir, 10), {"log": lambda _: None}
    vote, labelled = teacher_states([one, other], new, None, 3, **quiet)
    masks = [teacher_states(t, new, None, 3, **quiet)[1] for t in (one, other)]
    assert np.array_equal(labelled, masks[0] & masks[1]) and labelled.sum() == len(vote) < masks[0].sum()
    # the state of the mean probabilities, each teacher's lined up on the steps it labels
    (p1, m1), (p2, m2) = (teacher_probabilities(t, new, 9, 3, 0, quiet["log"], 0) for t in (one, other))
    mean = (p1[labelled[m1]] + p2[labelled[m2]]) / 2
    assert np.array_equal(vote, mean.argmax(1))
    # with a confidence, only the windows whose state has that mean probability, labelled the same
    sure, kept = teacher_states([one, other], new, None, 3, **quiet, confidence=0.9)
    confident = mean.max(1) >= 0.9
    assert 0 < confident.sum() < len(confident) and np.array_equal(kept[labelled], confident)
    assert not kept[~labelled].any() and np.array_equal(sure, vote[confident])
    # a teacher at a very high temperature is all doubt: the other one decides
    replace(ModelCard.from_json(other / "card.json"), temperature=1e6).to_json(other / "card.json")
    alone = teacher_states(one, new, None, 3, **quiet)[0][labelled[masks[0]]]
    assert np.array_equal(teacher_states([one, other], new, None, 3, **quiet)[0], alone)
    assert not np.array_equal(alone, teacher_states(other, new, None, 3, **quiet)[0][labelled[masks[1]]])
    with pytest.raises(ValueError, match="at least one teacher"):
        teacher_states([], new)
    with pytest.raises(ValueError, match=r"teacher_confidence is a probability .* in \[0, 1\); got 1"):
        config.adapted(unlabelled=(str(unlabelled_dir),), teacher=str(one), teacher_confidence=1)


def test_a_head_trained_beside_a_teachers_labels_knows_the_new_robot(data_dir, unlabelled_dir, tmp_path):
    teacher = tmp_path / "teacher"
    train_contact(TrainConfig(data=(str(data_dir),), model="mlp", epochs=1, lr=1e-3).adapted(lead=2), teacher,
                  progress=False, log=lambda _: None)  # fmt: skip
    config = TrainConfig(data=(str(data_dir),), epochs=1, lr=1e-3).adapted(
        unlabelled=(str(unlabelled_dir),), teacher=str(teacher), unlabelled_stride=3
    )
    card = train_contact(config, tmp_path / "head", progress=False, log=lambda _: None)
    alone = train_contact(config.adapted(unlabelled=(), teacher=()), tmp_path / "alone", progress=False,
                          log=lambda _: None)  # fmt: skip
    parts = load_splits(unlabelled_dir, 10, DEFAULT_SIGNALS, None, config.split, config.split_seed)
    labelled = teacher_states(teacher, parts["train"], None, 3, log=lambda _: None)[1].sum()
    assert card.training.train_windows == alone.training.train_windows + labelled
    assert card.robots == ("go1", "go2") and set(card.bounds) == {"go1", "go2"}
    assert set(card.metrics) == {"test", "test_unlabelled"}
    assert card.training.config.adaptation.teacher == (str(teacher),)
    assert ModelCard.from_json(tmp_path / "head" / "card.json") == card
    env = PIObservation(LocomotionEnv("go2"), contact_head=ContactHead.from_pretrained(tmp_path / "head"))
    assert env.reset(seed=0)[0]["contact"].shape == (4,)
    # a teacher trained beside its own teacher's labels, for the next round: its later samples line up
    again = train_contact(replace(config, model="mlp").adapted(lead=2), tmp_path / "round-2", progress=False,
                          log=lambda _: None)  # fmt: skip
    lead_alone = train_contact(replace(config, model="mlp").adapted(lead=2, unlabelled=(), teacher=()),
                               tmp_path / "lead-alone", progress=False, log=lambda _: None)  # fmt: skip
    assert again.training.train_windows == lead_alone.training.train_windows + labelled
    assert again.metrics["test_unlabelled"]["state_accuracy"] > 0.5
    for bad, match in (
        ({"unlabelled": (str(unlabelled_dir),), "teacher": None}, "needs a teacher"),
        ({"unlabelled": (str(data_dir),)}, r"robots \['go1'\] are in both data and unlabelled"),
    ):
        with pytest.raises(ValueError, match=match):
            train_contact(config.adapted(**bad), tmp_path / "bad", progress=False, log=lambda _: None)


@pytest.fixture(scope="module")
def per_robot(data_dir, unlabelled_dir, tmp_path_factory):
    config = TrainConfig(data=(str(data_dir), str(unlabelled_dir)), model="mlp", normalize="per_robot",
                         stride=3, epochs=1, lr=1e-3)  # fmt: skip
    out = tmp_path_factory.mktemp("model") / "per-robot"
    return config, out, train_contact(config, out, progress=False, log=lambda _: None)


def test_per_robot_normalization_reads_each_robot_whatever_its_units(per_robot, unlabelled_dir, tmp_path):
    config, out, card = per_robot
    # go2's signals in other units (x 2 + 1): a model normalized per robot trains on the same windows
    rescaled = tmp_path / "go2-rescaled"
    shutil.copytree(unlabelled_dir, rescaled)
    for shard in rescaled.glob("shard-*.h5"):
        with h5py.File(shard, "r+") as f:
            for episode in f["episodes"].values():
                for field in ("signals", "clean_signals"):
                    episode[field][...] = episode[field][...] * 2 + 1
    other = train_contact(replace(config, data=(config.data[0], str(rescaled))), tmp_path / "rescaled",
                          progress=False, log=lambda _: None)  # fmt: skip
    go2, again = card.normalization["go2"], other.normalization["go2"]
    np.testing.assert_allclose(again["mean"], 2 * np.asarray(go2["mean"]) + 1, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(again["std"], 2 * np.asarray(go2["std"]), rtol=1e-4)
    np.testing.assert_allclose(other.normalization["go1"]["std"], card.normalization["go1"]["std"], rtol=1e-5)
    assert other.metrics["test"]["state_accuracy"] == card.metrics["test"]["state_accuracy"]
    x, _ = model_inputs(
        ModelInput.RAW_WINDOWS, RolloutDataset(unlabelled_dir, 10, DEFAULT_SIGNALS), None, None, 5
    )
    one, two = (
        ContactHead.from_pretrained(d, backend="torch", robot="go2") for d in (out, tmp_path / "rescaled")
    )
    np.testing.assert_allclose(two.probabilities(x * 2 + 1), one.probabilities(x), atol=1e-3)
    # pooled, go2's units move the one mean and std every robot is read with
    pooled = train_contact(replace(config, normalize="pooled"), tmp_path / "pooled", progress=False,
                           log=lambda _: None)  # fmt: skip
    assert pooled.normalization is None


def test_evaluation_reads_each_robot_with_its_own_statistics(
    per_robot, data_dir, unlabelled_dir, monkeypatch
):
    _, out, card = per_robot
    monkeypatch.setattr(windows, "GROUP_WINDOWS", 50)  # scored a few episodes at a time, as all at once
    for robot, d in (("go1", data_dir), ("go2", unlabelled_dir)):
        predicted, _, test = predict_split(out, d, log=lambda _: None)
        head = ContactHead.from_pretrained(out, backend="torch", robot=robot)
        x, _ = model_inputs(ModelInput.RAW_WINDOWS, test, None, None, card.training.config.eval_stride)
        assert np.array_equal(head.model(torch.from_numpy(x)).argmax(1).numpy(), predicted)
        scale = card.normalization[robot]
        np.testing.assert_allclose(head.model.std.numpy(), scale["std"], rtol=1e-6)
    # a robot the card does not know: its own statistics, and the log says so
    said = []
    predict_split(out, data_dir, log=said.append)
    assert said == []
    model, saved = load_model(out)
    renamed = replace(saved, robots=("go2",), normalization={"go2": saved.normalization["go2"]})
    x, _, _ = split_inputs(model, renamed, data_dir, log=said.append)
    assert said == ["go1 is not among the model's robots ['go2']: normalized by its signals"]
    flat = torch.from_numpy(x).reshape(-1, x.shape[-1]).double()
    np.testing.assert_allclose(model.mean.numpy(), flat.mean(0).numpy(), rtol=1e-5, atol=1e-5)


def test_a_head_normalized_per_robot_is_made_for_one_robot(per_robot, data_dir, tmp_path):
    import onnxruntime

    config, out, _ = per_robot
    with pytest.raises(ValueError, match=r"by that robot's own statistics: say which robot it reads, robot= "
                       r"one of \['go1', 'go2'\]"):  # fmt: skip
        ContactHead.from_pretrained(out)
    with pytest.raises(ValueError, match=r"trained on robots \['go1', 'go2'\], not 'b2'"):
        ContactHead.from_pretrained(out, robot="b2")
    heads = {r: ContactHead.from_pretrained(out, backend="torch", robot=r) for r in ("go1", "go2")}
    assert PIObservation(LocomotionEnv("go2"), contact_head=heads["go2"]).reset(seed=0)[0][
        "contact"
    ].shape == (4,)
    with pytest.raises(ValueError, match=r"was made for 'go2' \(that robot's statistics and sample "
                       r"rate\); this env is 'go1': make it with robot='go1'"):  # fmt: skip
        PIObservation(LocomotionEnv("go1"), contact_head=heads["go2"])
    # each robot's ONNX graph holds its normalization
    x, _ = model_inputs(ModelInput.RAW_WINDOWS, RolloutDataset(data_dir, 10, DEFAULT_SIGNALS), None, None, 7)
    for robot, head in heads.items():
        session = onnxruntime.InferenceSession(head.export_onnx(tmp_path / f"{robot}.onnx"))
        np.testing.assert_allclose(
            session.run(None, {WINDOW_KEY: x})[0], head.predict({WINDOW_KEY: x}), atol=1e-4
        )
    assert np.abs(heads["go1"].predict({WINDOW_KEY: x}) - heads["go2"].predict({WINDOW_KEY: x})).max() > 0.01
    meta = json.loads(session.get_modelmeta().custom_metadata_map["pi_gym_card"])  # the last, go2's
    assert meta["robot"] == "go2" and list(meta["normalization"]) == ["go2"]
    with pytest.raises(ValueError, match=r"was made for 'go2', not 'go1': make one for 'go1'"):
        heads["go2"].dataset_inputs(RolloutDataset(data_dir, 10, DEFAULT_SIGNALS), "go1")
    opened = r"reads windows of 10 steps of \['joint_pos', .*, the dataset was opened with 12 steps of "
    with pytest.raises(ValueError, match=opened + r"\['joint_pos'\]: open it as RolloutDataset\(path, "):
        heads["go2"].dataset_inputs(RolloutDataset(data_dir, 12, ("joint_pos",)), "go2")
    for bad, match in (
        ({"model": "light_cnn"}, r"'light_cnn' has none \(a PI model's bounds are per robot already\)"),
        ({"normalize": "robot"}, r"normalize must be one of \('pooled', 'per_robot'\), got 'robot'"),
    ):
        with pytest.raises(ValueError, match=match):
            replace(config, **bad)


def test_robots_sampled_at_different_rates_train_one_head_made_for_each_rate(
    data_dir, unlabelled_dir, tmp_path
):
    slow = tmp_path / "go2-25hz"
    collect(CollectConfig("go2", gaits=("trot",), frictions=(1.0,), samples=600, out=str(slow),
                          episodes_per_shard=3, seconds=4.0, controller="reference", control_dt=0.04, seed=3),
            progress=False)  # fmt: skip
    with pytest.raises(ValueError, match=r"cannot join go2 datasets sampled every 0.04 s and every 0.02 s"):
        RolloutDataset(slow, 10).join(RolloutDataset(unlabelled_dir, 10))
    out = tmp_path / "mixed"
    config = TrainConfig(data=(str(data_dir), str(slow)), model="mlp", stride=3, epochs=1, lr=1e-3)
    card = train_contact(config, out, progress=False, log=lambda _: None)
    assert card.control_dt == {"go1": 0.02, "go2": 0.04}
    with pytest.raises(ValueError, match=r"at different sample periods \{'go1': 0.02, 'go2': 0.04\} s: say "
                       r"which robot it reads, robot= one of \['go1', 'go2'\]"):  # fmt: skip
        ContactHead.from_pretrained(out)
    head = ContactHead.from_pretrained(out, backend="torch", robot="go2")
    assert head.control_dt == 0.04 and ContactHead.from_pretrained(out, robot="go1").control_dt == 0.02
    obs, _ = PIObservation(LocomotionEnv("go2", control_dt=0.04), contact_head=head).reset(seed=0)
    assert obs["contact"].shape == (4,)
    with pytest.raises(ValueError, match=r"sampled every 0.04 s"):
        PIObservation(LocomotionEnv("go2"), contact_head=head)
    # a wrapper given the head's directory makes it for its env's robot
    wrapped = PIObservation(LocomotionEnv("go2", control_dt=0.04), contact_head=str(out))
    assert wrapped.contact_head.robot == "go2" and wrapped.contact_head.control_dt == 0.04
    with pytest.raises(ValueError, match=r"cannot join go2 datasets sampled every 0.04 s and every 0.02 s"):
        train_contact(replace(config, data=(str(slow), str(unlabelled_dir))), tmp_path / "two-rates")


def test_average_last_keeps_the_mean_of_the_last_epochs_weights(data_dir, tmp_path):
    from safetensors.torch import load_file

    config = TrainConfig(data=(str(data_dir),), model="mlp", epochs=3, lr=1e-3, stride=5)
    quiet = {"progress": False, "log": lambda _: None}

    def weights(run: TrainConfig, name: str) -> dict[str, torch.Tensor]:
        train_contact(run, tmp_path / name, **quiet)
        return load_file(str(tmp_path / name / "model.safetensors"))

    # the first two epochs of a three-epoch run are a two-epoch run's, so its last one is epoch 2's weights
    second, third = (
        weights(replace(config, epochs=2).adapted(average_last=1), "2"),
        weights(config.adapted(average_last=1), "3"),
    )
    mean = weights(config.adapted(average_last=2), "mean")
    assert not torch.equal(second["net.1.weight"], third["net.1.weight"])
    for name, value in mean.items():
        torch.testing.assert_close(value, (second[name] + third[name]) / 2)
    with pytest.raises(ValueError, match=r"average_last counts the last epochs .* 0 to epochs \(3\); got 4"):
        config.adapted(average_last=4)
