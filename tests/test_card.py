"""Model cards: every bundled card read and written back, unknown entries and other schema versions refused,
the defaults of entries older cards lack, and entries renamed since read under their old names."""

from __future__ import annotations

import json
import shlex
import shutil
from dataclasses import replace
from importlib import resources
from pathlib import Path

import pytest

from pi_gym.cli import build_parser
from pi_gym.contact import SCHEMA_VERSION, AdaptationConfig, ModelCard, TrainConfig, pretrained_names
from pi_gym.contact.card import CARD_KEYS, RENAMED_ENTRIES, upgraded
from pi_gym.contact.head import load_model
from pi_gym.contact.recipe import RENAMED_SETTINGS, settings
from pi_gym.morphology import Morphology
from pi_gym.timing import DEFAULT_CONTROL_DT

PRETRAINED = Path(str(resources.files("pi_gym") / "contact" / "pretrained"))

# what to_dict writes where a card lacks an entry: the schema version, and each entry's documented default
DEFAULTS = {
    "schema_version": SCHEMA_VERSION, "base": "base", "imu_site": None, "control_dt": DEFAULT_CONTROL_DT,
    "normalization": None, "temperature": 1.0, "calibration": None,
}  # fmt: skip
DATASET_DEFAULTS = {"controllers": None, "behaviours": None, "note": None}
TRAINING_DEFAULTS = json.loads(
    json.dumps({name: default for name, _, default in settings(TrainConfig(("d",)))} | {"command": None})
)


def card_json(name: str) -> dict:
    return json.loads((PRETRAINED / name / "card.json").read_text())


@pytest.mark.parametrize("name", pretrained_names())
def test_every_bundled_card_loads_and_writes_back_its_file_plus_the_defaults(name):
    raw = card_json(name)
    card = ModelCard.from_dict(raw)
    raw = upgraded(raw)  # the bundled cards keep the names they were written with
    assert ModelCard.from_dict(card.to_dict()) == card
    written = card.to_dict()
    assert list(written) == list(CARD_KEYS)
    expected = {
        **DEFAULTS,
        **raw,
        "schema_version": SCHEMA_VERSION,
        "legs": Morphology.from_dict(raw).to_dict()["legs"],  # the v1 cards' [name, [row, col]], whole
        "dataset": {**DATASET_DEFAULTS, **raw["dataset"]},
        "training": {**TRAINING_DEFAULTS, **raw["training"]},
    }
    assert written == expected
    assert load_model(name)[1] == card
    # its commands rerun from a checkout: each writes the directory the card names, by a relative path
    outs = [command.split(" --out ")[1].split()[0] for command in card.dataset.commands]
    assert outs == list(card.dataset.dirs), outs
    assert not Path(card.training.command.split(" --out ")[1].split()[0]).is_absolute()


def test_the_card_is_read_by_attribute_with_typed_parts():
    card = load_model("quadrupeds-mlp")[1]
    assert card.model.kind == "mlp" and card.model.config["hidden"] == [256, 256]
    assert card.robots == ("b2", "go1", "go2", "aliengo", "mini_cheetah") and card.window == 10
    assert card.bounds is None and set(card.normalization) == set(card.robots) and card.made_per_robot
    assert card.morphology.legs[0].name == "LF" and card.dataset.dirs[0] == "data/cross-mpc3/b2"
    run = card.training.config
    assert run.split == (0.7, 0.15, 0.15) and run.normalize == "per_robot" and run.reset_steps == 10
    assert run.readings == ("noisy", "clean")
    assert run.adaptation == AdaptationConfig(jitter=0, reset_weight=4, average_last=4)
    # re-scored at every step (benchmarks/contact_head.py --rescore): its command, as recorded, scores so
    assert (
        run.eval_stride == 1 and card.training.command == card_json("quadrupeds-mlp")["training"]["command"]
    )
    assert load_model("b2")[1].bounds["b2"].meta["robot"] == "b2"


def test_an_unknown_entry_is_refused_in_one_line_naming_it_and_the_known_ones(tmp_path):
    raw = card_json("b2")
    with pytest.raises(ValueError) as refused:
        ModelCard.from_dict({**raw, "colour": "red"})
    message = str(refused.value)
    assert "\n" not in message
    assert message.startswith("the model card has the unknown entries ['colour']; it takes ['schema_version'")
    assert "'control_dt'" in message and "'calibration'" in message
    for part, what in (("model", "model"), ("dataset", "dataset record"), ("training", "training record")):
        with pytest.raises(
            ValueError, match=rf"the card's {what} has the unknown entries \['colour'\]; it takes"
        ):
            ModelCard.from_dict({**raw, part: {**raw[part], "colour": "red"}})
    with pytest.raises(
        ValueError, match=r"it takes \[.*'lead', .*'average_last', 'train_windows', .*'command'\]"
    ):
        ModelCard.from_dict({**raw, "training": {**raw["training"], "colour": "red"}})
    # loading a model directory names its card
    folder = tmp_path / "b2"
    shutil.copytree(PRETRAINED / "b2", folder)
    (folder / "card.json").write_text(json.dumps({**raw, "colour": "red"}))
    with pytest.raises(
        ValueError, match=r"b2/card.json: the model card has the unknown entries \['colour'\]"
    ):
        load_model(folder)


def test_a_card_of_another_schema_version_or_without_an_entry_is_refused():
    raw = card_json("b2")
    with pytest.raises(ValueError, match=r"schema version 2; this pi-gym reads version 1 .*: update pi-gym"):
        ModelCard.from_dict({**raw, "schema_version": 2})
    assert ModelCard.from_dict({**raw, "schema_version": SCHEMA_VERSION}) == ModelCard.from_dict(raw)
    without = {k: v for k, v in raw.items() if k not in ("bounds", "metrics")}
    with pytest.raises(ValueError, match=r"^the model card lacks the entries \['bounds', 'metrics'\]$"):
        ModelCard.from_dict(without)
    training = {k: v for k, v in raw["training"].items() if k not in ("data", "seconds")}
    with pytest.raises(ValueError, match=r"the card's training record lacks the entries \['data'\]"):
        ModelCard.from_dict({**raw, "training": training})
    with pytest.raises(ValueError, match=r"the card's training record lacks the entries \['seconds'\]"):
        ModelCard.from_dict({**raw, "training": {**training, "data": raw["training"]["data"]}})
    with pytest.raises(ValueError, match="a model card is a JSON object, got list"):
        ModelCard.from_dict([raw])


def test_a_card_written_before_an_entry_takes_its_default():
    raw = card_json("b2")
    old = {k: v for k, v in raw.items() if k not in ("control_dt", "temperature", "calibration", "imu_site")}
    dropped = ("command", "reset_steps", "versions", "readings", "data_strides", "model_config")
    old["training"] = {k: v for k, v in raw["training"].items() if k not in dropped}
    card = ModelCard.from_dict(old)
    assert card.control_dt == DEFAULT_CONTROL_DT and card.temperature == 1.0 and card.calibration is None
    assert card.morphology.imu_site is None and card.training.command is None
    run = card.training.config
    assert run.reset_steps == 0 and run.readings == ("noisy",) and run.adaptation == AdaptationConfig()
    # a rate recorded as unknown (null) is the default too, as a head has always read it
    assert ModelCard.from_dict({**raw, "control_dt": None}).control_dt == DEFAULT_CONTROL_DT
    # a card of before schema version 1 (the b2-v1 head's, as its commit bebd84e wrote it), its legs as
    # [name, [row, col]]
    raw_v0 = json.loads((Path(__file__).parent / "data" / "card-v0.json").read_text())
    v1 = ModelCard.from_dict(raw_v0)
    assert "control_dt" not in raw_v0 and v1.control_dt == DEFAULT_CONTROL_DT
    assert v1.temperature == 1.0 and v1.dataset.controllers is None and v1.training.config.window is None
    assert [leg.cell for leg in v1.morphology.legs] == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_a_card_written_when_null_stood_for_stride_keeps_its_test_windows():
    raw = card_json("b2")
    # before eval_stride defaulted to 1 (every step), null stood for stride: test windows every 30 steps
    old = {**raw, "training": {**raw["training"], "stride": 30, "eval_stride": None}}
    card = ModelCard.from_dict(old)
    assert card.training.config.eval_stride == 30
    command = card.training.command
    assert command == f"{old['training']['command']} --eval-stride 30"
    # the command it records reruns those windows (and an old option's name)
    with pytest.warns(FutureWarning, match="--versions is renamed --readings"):
        args = build_parser("train-contact").parse_args(shlex.split(command)[1:])
    assert (args.stride, args.eval_stride) == (30, 30)
    # written back with its stride, read the same; a record of before the setting reads as null did
    assert card.to_dict()["training"]["eval_stride"] == 30 and ModelCard.from_dict(card.to_dict()) == card
    lacking = {k: v for k, v in old["training"].items() if k != "eval_stride"}
    assert ModelCard.from_dict({**old, "training": lacking}) == card
    # at stride 1 its windows are every step, today's default: the command as it was
    every = ModelCard.from_dict({**old, "training": {**old["training"], "stride": 1}})
    assert every.training.config.eval_stride == 1 and every.training.command == old["training"]["command"]
    # a stride recorded is kept, and a new run scores every step
    assert (
        ModelCard.from_dict({**old, "training": {**old["training"], "eval_stride": 5}}).training.command
        == (old["training"]["command"])
    )
    assert TrainConfig(("d",), stride=30).eval_stride == 1


def test_a_card_written_before_a_rename_reads_its_old_entries_as_the_new_ones():
    # a card as it was written before normalize and readings were named so, the entries in their places
    old_entries, old_settings = (
        {new: old for old, new in r.items()} for r in (RENAMED_ENTRIES, RENAMED_SETTINGS)
    )
    current = card_json("quadrupeds-mlp")
    raw = {old_entries.get(k, k): v for k, v in current.items()}
    raw["training"] = {old_settings.get(k, k): v for k, v in current["training"].items()}
    assert {"standardisation", "training"} <= set(raw) and "normalization" not in raw
    assert {"standardise", "versions"} <= set(raw["training"]) and "readings" not in raw["training"]
    card = ModelCard.from_dict(raw)
    assert set(card.normalization) == set(card.robots) and card.normalization == raw["standardisation"]
    run = card.training.config
    assert run.normalize == "per_robot" and run.readings == ("noisy", "clean")
    # written back under the new names, in the same places, and read the same either way
    written = card.to_dict()
    assert "standardisation" not in written and written["normalization"] == raw["standardisation"]
    assert list(written["training"]).index("readings") == list(raw["training"]).index("versions")
    assert {"normalize": "per_robot", "readings": ["noisy", "clean"]}.items() <= written["training"].items()
    assert not set(RENAMED_SETTINGS) & set(written["training"]) and not set(RENAMED_ENTRIES) & set(written)
    assert ModelCard.from_dict(written) == card == load_model("quadrupeds-mlp")[1]
    # an entry under both names is refused, naming both
    with pytest.raises(ValueError, match=r"holds 'standardisation' \(now 'normalization'\) under both"):
        ModelCard.from_dict({**raw, "normalization": None})
    both = {**raw, "training": {**raw["training"], "readings": ["noisy"]}}
    with pytest.raises(ValueError, match=r"training record holds 'versions' \(now 'readings'\) under both"):
        ModelCard.from_dict(both)
    # the new Python name only
    with pytest.raises(TypeError, match="unexpected keyword argument 'standardise'"):
        TrainConfig(("d",), standardise="per_robot")


def test_a_card_round_trips_through_its_json_file(tmp_path):
    card = load_model("quadrupeds")[1]
    per_robot = replace(card, control_dt={**dict.fromkeys(card.robots, 0.02), "b2": 0.026})
    per_robot.to_json(tmp_path / "card.json")
    again = ModelCard.from_json(tmp_path / "card.json")
    assert again == per_robot and again.control_dt_for("b2") == 0.026 and again.made_per_robot
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match=r"bad.json is not a readable model card: Expecting"):
        ModelCard.from_json(tmp_path / "bad.json")
    with pytest.raises(ValueError, match=r"no\.json is not a readable model card"):
        ModelCard.from_json(tmp_path / "no.json")
