"""The ``pi-gym`` command.

Every expected mistake (a bad argument, an unknown env id, a missing folder, a damaged file) ends the command
with one line on stderr, ``pi-gym: error: ...``, and exit status 2; ``--debug`` shows the traceback instead.
The options of ``collect``, ``train-contact`` and ``train`` are built with ``argparse`` from their config
dataclasses (:class:`~pi_gym.datasets.CollectConfig`, :class:`~pi_gym.contact.recipe.TrainConfig`,
:class:`~pi_gym.policies.train.RunConfig`): one option per field, its help from the field's ``Args:`` entry
(read by ``docstring_parser``), its default from the dataclass. Only the chosen command's arguments are
built, so a command imports only what it runs (``collect`` and ``stats`` never import torch). The layer is
argparse's, not tyro's, because tyro prints a usage error as a boxed panel of several lines and takes a list
as separate words, where every command in the docs and the heads' cards writes ``--gait trot,crawl``.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import re
import sys
import types
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple, Union, get_args, get_origin, get_type_hints

import docstring_parser
import gymnasium as gym

from .adapters import step_seconds
from .extras import MissingExtraError
from .registration import PI_IDS, make
from .signals import DEFAULT_SIGNALS, SIGNALS

USER_ERRORS = (ValueError, OSError, gym.error.Error, MissingExtraError)
"""What a command raises on a user's mistake: bad values, missing or damaged files, unknown env ids, an
optional dependency not installed. Anything else is a bug and keeps its traceback."""


def _signals(text: str) -> tuple[str, ...]:
    return tuple(SIGNALS) if text == "all" else tuple(s.strip() for s in text.split(",") if s.strip())


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        value = None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object such as '{{\"key\": 1}}', got {text!r}")
    return value


def view(args: argparse.Namespace) -> None:
    """Render the PIs of a random-action rollout to a PNG or GIF."""
    env = (
        gym.make(args.env_id, window=args.window)
        if args.env_id in PI_IDS
        else make(args.env_id, window=args.window, signals=args.signals)
    )
    layout = env.get_wrapper_attr("layout")
    env.action_space.seed(args.seed)
    obs, _ = env.reset(seed=args.seed)
    observations = [obs]
    for _ in range(args.steps - 1):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        if terminated or truncated:
            break
    from .viz import save_rollout

    path = save_rollout(observations, layout, args.out, dt=step_seconds(env), rows=args.rows, fps=args.fps)
    env.close()
    print(f"wrote {path} ({len(observations)} steps of {args.env_id})")


def calibrate_cmd(args: argparse.Namespace) -> None:
    """Calibrate global bounds on a random-action rollout and save them as JSON."""
    from .calibration import calibrate

    env = gym.make(args.env_id)
    bounds = calibrate(env, args.steps, args.signals, seed=args.seed)
    bounds.meta["command"] = " ".join(["pi-gym", *args.argv])
    bounds.save(args.out)
    print(f"wrote {args.out}: {', '.join(bounds.values)} from {args.steps} steps of {args.env_id}")


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def _names_from(choices: Sequence[str]) -> Callable[[str], tuple[str, ...]]:
    """A parser of comma-separated names, each one of ``choices``."""

    def parse(text: str) -> tuple[str, ...]:
        names = _names(text)
        if not names or any(n not in choices for n in names):
            raise argparse.ArgumentTypeError(
                f"expected comma-separated names from {', '.join(choices)}, got {text!r}"
            )
        return names

    return parse


def collect_cmd(args: argparse.Namespace) -> None:
    """Collect a rollout dataset with a controller (``--controller``: mpc, the default, or reference)."""
    from .datasets import CollectConfig, RolloutDataset, collect, statistics

    config = _config(CollectConfig, args, **({"noise": {}} if args.no_noise else {}))
    summary = collect(config, workers=args.workers, ray_address=args.ray_address)
    print(
        f"{args.out}: {summary['samples']} samples in {summary['shards']} shards "
        f"({summary['resumed']} resumed, {summary['recollected']} re-collected)"
    )
    _print_stats(statistics(RolloutDataset(args.out)))


def stats_cmd(args: argparse.Namespace) -> None:
    """Print the contact statistics of a rollout dataset."""
    from .datasets import RolloutDataset, statistics

    _print_stats(statistics(RolloutDataset(args.data)))


def _print_stats(rows: list[dict]) -> None:
    several = len({r["behaviour"] for r in rows}) > 1  # the behaviour is named only where there are several
    print(
        f"| {'behaviour, ' if several else ''}gait | friction | episodes | falls | steps | duty factor LF RF "
        "LH RH | mean duty | slip fraction | slips /foot/s | contact changes /foot/s |"
    )
    print("|---|---:|---:|---:|---:|---|---:|---:|---:|---:|")
    for r in rows:
        duty = " ".join(f"{v:.2f}" for v in r["duty_factor"])
        rates = [
            _number(r["slip_fraction"], ".1%"), _number(r["slip_events_per_foot_s"], ".2f"),
            _number(r["contact_changes_per_foot_s"], ".2f"),
        ]  # fmt: skip
        group = f"{r['behaviour']}, {r['gait']}" if several else r["gait"]
        print(
            f"| {group} | {r['friction']} | {r['episodes']} | {r['falls']} | {r['steps']} | {duty} | "
            f"{r['duty_factor_mean']:.2f} | {' | '.join(rates)} |"
        )


def _number(value: float, spec: str) -> str:
    """``value`` formatted by ``spec``, or ``-`` for NaN (a dataset that did not record it)."""
    return "-" if math.isnan(value) else format(value, spec)


def train_contact_cmd(args: argparse.Namespace) -> None:
    """Train a contact classifier on rollout datasets."""
    import torch

    from .contact.fit import train_contact
    from .contact.recipe import AdaptationConfig, TrainConfig

    if args.threads:
        torch.set_num_threads(args.threads)
    adaptation = _config(AdaptationConfig, args)
    config = _config(TrainConfig, args, name=args.name or Path(args.out).name, adaptation=adaptation)
    card = train_contact(config, args.out, progress=not args.no_progress)
    print(json.dumps(card.metrics["test"]))


def heads_cmd(args: argparse.Namespace) -> None:
    """Print the bundled contact heads, one line each, with their cards' headline numbers."""
    from .contact.head import bundled_heads

    print(f"{'head':<18} {'model':<11} {'window':>6} {'test acc.':>9} {'MPC walk':>8}  robots")
    for h in bundled_heads():
        acc, walk = h["state_accuracy"], h["walking_agreement"]
        print(
            f"{h['name']:<18} {h['kind']:<11} {h['window']:>6} "
            f"{f'{acc:.1%}' if acc else '-':>9} "
            f"{f'{walk:.1%}' if walk else '-':>8}  {', '.join(h['robots'])}"
        )
    print(
        "test acc.: state accuracy (all four feet right) at every step of the head's test split "
        "(docs/contact.md: how each was split); MPC walk: the lowest over its robots of the per-foot "
        "agreement with the simulator at every step of fresh MPC walking"
    )


def eval_contact_cmd(args: argparse.Namespace) -> None:
    """Evaluate a saved contact model; the last line is the metrics as JSON with --json."""
    from .contact.evaluate import evaluate_model

    metrics = evaluate_model(
        args.model, args.data, args.split, args.friction, args.gait, log=lambda m: print(m, file=sys.stderr),
        stride=args.stride,
    )  # fmt: skip
    if args.json:
        print(json.dumps(metrics))
        return
    legs = " ".join(f"{leg} {v:.4f}" for leg, v in metrics["leg_accuracy"].items())
    f1 = " ".join(f"{leg} {v:.4f}" for leg, v in metrics["foot_f1"].items())
    print(
        f"{metrics['samples']} samples: state accuracy {metrics['state_accuracy']:.4f}, state macro F1 "
        f"{metrics['state_macro_f1']:.4f}\nleg accuracy {legs} (mean {metrics['leg_avg_accuracy']:.4f})\n"
        f"foot F1 {f1} (mean {metrics['foot_f1_mean']:.4f})"
    )


def train_cmd(args: argparse.Namespace) -> None:
    """Train an SB3 agent on raw, stacked or PI observations."""
    from .policies.train import RunConfig, train

    record = train(
        _config(RunConfig, args), args.out, progress=not args.no_progress, resume=args.resume,
        allow_new_commit=args.allow_new_commit,
    )  # fmt: skip
    final = record["final"]
    print(
        f"{args.out}: {record['trained_steps']} steps, {record['steps_per_second']:.0f} steps/s, return "
        f"{final['return']:.1f} over {final['episodes']} episodes (fall rate {final['fell']:.2f})"
    )


def evaluate_cmd(args: argparse.Namespace) -> None:
    """Evaluate a saved run; the last line is the result as JSON."""
    from .policies.train import evaluate

    print(json.dumps(evaluate(args.run_dir, args.episodes, not args.no_progress, args.checkpoint)))


def field_docs(cls: type) -> dict[str, str]:
    """Each field's entry of a dataclass's Google-style ``Args:`` docstring section, as plain text.

    Read with ``docstring_parser``; an entry may document several fields at once (``epochs, batch_size: The
    recipe.``); reST markup (``code``, :data:`NAME`) is written plainly.

    Example:
        >>> from pi_gym.datasets import CollectConfig
        >>> field_docs(CollectConfig)["seconds"]
        'Length of an episode, seconds.'
    """
    docs: dict[str, str] = {}
    for param in docstring_parser.parse(
        inspect.getdoc(cls) or "", docstring_parser.DocstringStyle.GOOGLE
    ).params:
        text = re.sub(r":\w+:`~?([^`]*)`", r"\1", " ".join((param.description or "").split())).replace(
            "``", ""
        )
        docs.update(dict.fromkeys(param.arg_name.split(", "), text))
    return docs


def _value_parser(hint: Any) -> Callable[[str], Any]:
    """The parser of a command-line value of a field typed ``hint`` (``X | None`` parses as ``X``)."""
    if get_origin(hint) in (Union, types.UnionType):
        (hint,) = (a for a in get_args(hint) if a is not type(None))
    if hint in (int, float, str):
        return hint
    origin, items = get_origin(hint), get_args(hint)
    if origin is tuple and set(items) - {Ellipsis} == {float}:
        return _floats
    if origin is tuple and set(items) - {Ellipsis} == {int}:
        return _ints
    if origin is tuple and set(items) - {Ellipsis} == {str}:
        return _names
    if origin is dict:
        return _json_object
    raise TypeError(f"no command-line parser for a field of type {hint!r}")


def add_config_arguments(
    parser: argparse.ArgumentParser,
    cls: type,
    *,
    flags: Mapping[str, str] | None = None,
    choices: Mapping[str, Sequence[str]] | None = None,
    parsers: Mapping[str, Callable[[str], Any]] | None = None,
    required: Sequence[str] = (),
    skip: Sequence[str] = (),
    renamed: Mapping[str, str] | None = None,
) -> None:
    """One option per field of the dataclass ``cls``, its default and help taken from the dataclass.

    The option of field ``name`` is ``--name`` with ``-`` for ``_`` (or ``flags[name]``) and stores ``name``;
    a field without default is a required option. Values are parsed by the field's type: numbers and strings
    as themselves, tuples as comma-separated lists, dicts as JSON objects.

    Args:
        parser: The (sub)command's parser.
        cls: The config dataclass.
        flags: Option names that differ from the field names (``{"gaits": "--gait"}``).
        choices: The valid values of a field; a tuple field takes a comma-separated list of them.
        parsers: Value parsers that differ from the field type's.
        required: Fields whose option is required although the dataclass has a default.
        skip: Fields with no option (the command sets them itself, or leaves the default).
        renamed: Fields renamed since, old name -> field: the old option (``--old-name``) is still taken,
            with a warning (:func:`add_renamed_option`).

    Example:
        >>> from pi_gym.datasets import CollectConfig
        >>> p = argparse.ArgumentParser()
        >>> add_config_arguments(p, CollectConfig, flags={"gaits": "--gait"}, skip=("noise",))
        >>> p.parse_args(["--robot", "b2", "--gait", "trot,crawl"]).gaits
        ('trot', 'crawl')
    """
    flags, choices, parsers = flags or {}, choices or {}, parsers or {}
    docs, hints, options = field_docs(cls), get_type_hints(cls), {}
    for field in dataclasses.fields(cls):
        if field.name in skip:
            continue
        has_factory = field.default_factory is not dataclasses.MISSING
        default = field.default_factory() if has_factory else field.default
        missing = default is dataclasses.MISSING
        kwargs: dict[str, Any] = {"type": parsers.get(field.name) or _value_parser(hints[field.name])}
        help_text = docs.get(field.name, "")
        if field.name in choices:
            if kwargs["type"] is _names:
                kwargs["type"] = _names_from(choices[field.name])
                help_text += f" Comma-separated, from: {', '.join(choices[field.name])}."
            else:
                kwargs["choices"] = choices[field.name]
        options[field.name] = parser.add_argument(
            flags.get(field.name, "--" + field.name.replace("_", "-")),
            dest=field.name,
            default=None if missing else default,
            required=missing or field.name in required,
            help=help_text,
            **kwargs,
        )
    for old, new in (renamed or {}).items():
        add_renamed_option(parser, "--" + old.replace("_", "-"), options[new])


class _RenamedOption(argparse.Action):
    """An option's old name: it stores the value as the option does, warning that it was renamed."""

    def __init__(self, option_strings: list[str], dest: str, *, new: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        message = f"{option_string} is renamed {self.new} (the old name still works, for now)"
        warnings.warn(message, FutureWarning, stacklevel=2)
        setattr(namespace, self.dest, values)


def add_renamed_option(parser: argparse.ArgumentParser, old: str, option: argparse.Action) -> None:
    """Take ``old``, an old name of the value option ``option`` (``parser.add_argument``'s result), as it.

    The old name stores the same field with the same parser and choices and is left out of the help; each
    use warns, a :class:`FutureWarning` naming the new option (``pi-gym`` prints it as one line,
    ``pi-gym: warning: ...``).

    Example:
        >>> p = argparse.ArgumentParser()
        >>> add_renamed_option(p, "--colour", p.add_argument("--color", default="red"))
        >>> with warnings.catch_warnings(record=True) as caught:
        ...     warnings.simplefilter("always")
        ...     p.parse_args(["--colour", "blue"]).color, str(caught[0].message)
        ('blue', '--colour is renamed --color (the old name still works, for now)')
    """
    parser.add_argument(
        old, action=_RenamedOption, new=option.option_strings[0], dest=option.dest, type=option.type,
        choices=option.choices, metavar=option.metavar, default=argparse.SUPPRESS, help=argparse.SUPPRESS,
    )  # fmt: skip


def _config(cls: type, args: argparse.Namespace, **values: Any) -> Any:
    """``cls`` from the parsed options of its fields, ``values`` replacing or adding some."""
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(cls) if hasattr(args, f.name)}
    return cls(**{**given, **values})


class _HelpFormatter(argparse.HelpFormatter):
    """Help texts taken literally, with each option's default (lists written as typed: comma-separated)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        help_text = (action.help or "").replace("%", "%%")
        default = action.default
        if action.required or default is None or default is False or default == argparse.SUPPRESS:
            return help_text
        if "(default" in help_text or default in ((), ""):  # said already, or nothing to show
            return help_text
        if isinstance(default, tuple):
            shown = ",".join(map(str, default))
        elif isinstance(default, dict):
            shown = json.dumps(default)
        else:
            shown = str(default)
        return f"{help_text} (default: {shown.replace('%', '%%')})".lstrip()


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line, ``pi-gym: error: ...``, and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        command = self.prog.removeprefix("pi-gym").strip()
        _fail(f"{command}: {message}" if command else message)


def _warning_line(message: Warning | str, *_: Any, **__: Any) -> None:
    """Show a warning as ``pi-gym: warning: ...``, one line on stderr (a ``warnings.showwarning``)."""
    print(f"pi-gym: warning: {' '.join(str(message).split())}", file=sys.stderr)


def _fail(message: str) -> None:
    print(f"pi-gym: error: {' '.join(message.split())}", file=sys.stderr)
    sys.exit(2)


def _view_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("env_id", help="A Gymnasium id (e.g. Ant-v5) or a pi_gym/PI-* id.")
    p.add_argument("--steps", type=_positive_int, default=60, help="Rollout length.")
    p.add_argument("--out", required=True, help="Output file, *.png or *.gif.")
    p.add_argument("--window", type=int, default=10, help="Steps in a PI's window.")
    p.add_argument("--signals", type=_signals, default=DEFAULT_SIGNALS, help="Comma-separated, or 'all'.")
    p.add_argument("--seed", type=int, default=0, help="Seed of the env and the random actions.")
    p.add_argument("--rows", type=_positive_int, default=4, help="Moments shown in a PNG.")
    p.add_argument("--fps", type=_positive_int, default=10, help="Frames per second of a GIF.")


def _calibrate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("env_id", help="A Gymnasium id, e.g. Ant-v5.")
    p.add_argument("--steps", type=_positive_int, default=20000, help="Rollout length.")
    p.add_argument("--signals", type=_signals, default=tuple(SIGNALS), help="Comma-separated, or 'all'.")
    p.add_argument("--seed", type=int, default=0, help="Seed of the env and the random actions.")
    p.add_argument("--out", required=True, help="Output file, *.json.")


def _collect_arguments(p: argparse.ArgumentParser) -> None:
    from .datasets import CollectConfig
    from .datasets.behaviours import BEHAVIOURS
    from .envs import CONTROLLERS, ROBOTS, TERRAINS
    from .envs.gaits import GAITS

    add_config_arguments(
        p, CollectConfig,
        flags={
            "terrains": "--terrain", "gaits": "--gait", "frictions": "--friction",
            "behaviours": "--behaviour",
        },
        choices={
            "robot": tuple(ROBOTS), "terrains": TERRAINS, "gaits": tuple(GAITS),
            "controller": tuple(CONTROLLERS), "behaviours": tuple(BEHAVIOURS),
        },
        required=("samples", "out"), skip=("noise",),
    )  # fmt: skip
    p.add_argument("--no-noise", action="store_true", help="No sensor noise.")
    p.add_argument("--workers", type=_positive_int, default=1, help="Worker processes.")
    p.add_argument("--ray-address", default=None, help="Run the shards on a Ray cluster (pi-gym[ray]).")


def _stats_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", help="Dataset directory.")


def _train_contact_arguments(p: argparse.ArgumentParser) -> None:
    from .contact.models import MODELS
    from .contact.recipe import (
        NORMALIZATIONS,
        READINGS,
        RENAMED_SETTINGS,
        SPLIT_UNITS,
        AdaptationConfig,
        TrainConfig,
    )

    add_config_arguments(
        p, TrainConfig, flags={"gaits": "--gait", "frictions": "--friction"},
        choices={
            "model": tuple(MODELS), "readings": READINGS, "normalize": NORMALIZATIONS,
            "split_by": SPLIT_UNITS,
        },
        parsers={"signals": _signals},
        skip=("name", "adaptation"), renamed=RENAMED_SETTINGS,
    )  # fmt: skip
    add_config_arguments(p, AdaptationConfig)
    p.add_argument("--out", required=True, help="Output directory: weights, card, metrics.csv, tensorboard/.")
    name_help = f"{field_docs(TrainConfig)['name']} (default: the --out folder's name)"
    p.add_argument("--name", default=None, help=name_help)
    p.add_argument("--threads", type=int, default=0, help="Torch threads (0: torch's default).")
    p.add_argument("--no-progress", action="store_true", help="No progress bar.")


def _eval_contact_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="A bundled head's name or a train-contact directory.")
    p.add_argument("--data", required=True, help="Dataset directory.")
    p.add_argument("--split", default="test", choices=["all", "train", "val", "test"], help="Episodes used.")
    p.add_argument(
        "--gait",
        type=_names,
        default=None,
        help="Keep only these gaits (default: the model's training gaits).",
    )
    p.add_argument(
        "--friction", type=_floats, default=None, help="Keep only these frictions (default: every friction)."
    )
    p.add_argument(
        "--stride", type=_positive_int, default=1,
        help="Score every N-th step of each episode (default 1: every step; strided windows can fall at one "
        "phase of a gait and overstate accuracy).",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="Print the metrics as one JSON line.")


def _train_arguments(p: argparse.ArgumentParser) -> None:
    from .policies.train import ALGOS, OBS_MODES, RunConfig

    add_config_arguments(
        p, RunConfig, flags={"env_id": "--env"}, choices={"algo": tuple(ALGOS), "obs": tuple(OBS_MODES)}
    )
    p.add_argument("--out", required=True, help="Run directory.")
    p.add_argument(
        "--resume", action="store_true",
        help="Go on from the last resume point in --out (PPO; saved every --checkpoint-freq steps).",
    )  # fmt: skip
    p.add_argument(
        "--allow-new-commit", action="store_true",
        help="Resume a run that other code (another commit, or changes) trained; the record lists both.",
    )  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="No progress bar.")


def _evaluate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN", help="Run directory written by pi-gym train.")
    p.add_argument(
        "--episodes", type=_positive_int, default=10,
        help="Episodes to average over: the first of the run's fixed evaluation set, deterministic actions.",
    )  # fmt: skip
    p.add_argument(
        "--checkpoint", type=_positive_int, default=None, metavar="STEPS",
        help="Evaluate the run's checkpoint of this step (in RUN/checkpoints) instead of its final agent.",
    )  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="No progress bar.")


class _Command(NamedTuple):
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], None]


COMMANDS = {
    "view": _Command("render the PIs of a rollout (random actions) to a PNG or GIF", _view_arguments, view),
    "calibrate": _Command(
        "global bounds from a random-action rollout, saved as JSON", _calibrate_arguments, calibrate_cmd
    ),
    "collect": _Command(
        "collect a rollout dataset (HDF5 shards) with a controller (mpc or reference)",
        _collect_arguments,
        collect_cmd,
    ),
    "stats": _Command("contact statistics of a rollout dataset", _stats_arguments, stats_cmd),
    "train-contact": _Command(
        "train a contact classifier (the paper's recipe)", _train_contact_arguments, train_contact_cmd
    ),
    "heads": _Command("list the bundled contact heads and their headline numbers", lambda p: None, heads_cmd),
    "eval-contact": _Command(
        "contact metrics of a saved model on a dataset", _eval_contact_arguments, eval_contact_cmd
    ),
    "train": _Command(
        "train a PPO or SAC agent on raw, stacked or PI observations", _train_arguments, train_cmd
    ),
    "evaluate": _Command("returns of a saved run's agent", _evaluate_arguments, evaluate_cmd),
}
"""The subcommands: help line, argument builder, function."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``pi-gym`` parser, with the arguments of ``command`` only (of none if None).

    Example:
        >>> build_parser("stats").parse_args(["stats", "data/b2"]).data
        'data/b2'
    """
    debug = argparse.ArgumentParser(add_help=False)
    debug.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="Show the traceback of an error."
    )
    parser = _Parser(
        prog="pi-gym", description="Proprioceptive Images for legged-robot RL.", parents=[debug],
        formatter_class=_HelpFormatter,
    )  # fmt: skip
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, spec in COMMANDS.items():
        p = commands.add_parser(
            name, help=spec.help, description=spec.help, parents=[debug], formatter_class=_HelpFormatter
        )
        if name == command:
            spec.arguments(p)
        p.set_defaults(run=spec.run)
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``pi-gym``: run a command; a user's mistake exits with one line and status 2."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    with warnings.catch_warnings():
        warnings.showwarning = _warning_line  # an old option name's warning, in one line
        args = build_parser(command if command in COMMANDS else None).parse_args(argv)
    args.argv = argv
    out = Path(args.out) if getattr(args, "out", None) else None
    fresh = out is not None and not out.exists()
    try:
        args.run(args)
    except BaseException as err:
        if fresh and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # made by the failed command, and left empty: no stray run directory
        if not isinstance(err, USER_ERRORS) or getattr(args, "debug", False):
            raise
        _fail(str(err) or type(err).__name__)


if __name__ == "__main__":
    main()
