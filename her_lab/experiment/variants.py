"""Variants: named changes to a task's preset, and the one way to build a run's config.

A variant is one row of ``VARIANTS``: a name, what it changes in words, the preset it starts
from and the config fields it sets. ``build_config`` turns (env, preset, changes, FIELD=VALUE
overrides) into a config; the CLI's `her-lab train`, the sweep, the benchmarks and the
notebooks all call it, so a variant means the same config wherever it runs.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from her_lab.config import DDPGConfig, HERConfig, ddpg_preset, her_preset
from her_lab.her import GoalStrategy


class ExperimentError(ValueError):
    """Bad input to an experiment (a config, a variant, a grid): one line that says what to do."""


@dataclass(frozen=True)
class Variant:
    """One named change to a preset: ``changes`` maps HERConfig fields to their new values."""

    name: str
    about: str
    changes: Mapping[str, Any] = field(default_factory=dict)
    preset: str = "fast"

    def config(self, env_id: str, overrides: Mapping[str, Any] | None = None) -> HERConfig:
        """The preset for ``env_id`` with this variant's changes, then ``overrides``, applied."""
        cfg = build_config(env_id, self.preset, self.changes)
        return replace_fields(cfg, dict(overrides or {}))


_FOUR = {"normalize": True, "networks": "mlp", "hidden_sizes": (256, 256, 256), "critic_weight_decay": 0.0,
         "grasped_start_prob": 0.5, "terminal_on_timeout": False}
_FUTURE = {"strategy": GoalStrategy.FUTURE, "k": 4}


CYCLE_TARGETS = "cycle-targets"
"""The preset the removals below were measured against: for PickAndPlace the tuned recipe with
its targets updated once per cycle (config.HER_CYCLE_TARGETS); for Reach and Push, the preset."""


def _rows(*variants: Variant) -> dict[str, Variant]:
    return {v.name: v for v in variants}


VARIANTS: dict[str, Variant] = _rows(
    # her_lab's tuned recipe (the preset); the same with the targets updated once per cycle, and
    # that recipe with one ingredient changed or removed
    Variant("default", "the task's tuned preset"),
    Variant("cycle-targets", "the tuned preset with the targets updated once per cycle", preset=CYCLE_TARGETS),
    Variant("future", "future goals, k = 4 (the recipe)", {"strategy": GoalStrategy.FUTURE}, CYCLE_TARGETS),
    Variant("final", "final goal only, k = 4 (report: k = 1)", {"strategy": GoalStrategy.FINAL}, CYCLE_TARGETS),
    Variant("final-k1", "final goal only, k = 1", {"strategy": GoalStrategy.FINAL, "k": 1}, CYCLE_TARGETS),
    Variant("episode", "goals from anywhere in the episode", {"strategy": GoalStrategy.EPISODE}, CYCLE_TARGETS),
    Variant("random", "goals from any stored episode", {"strategy": GoalStrategy.RANDOM}, CYCLE_TARGETS),
    Variant("none", "no relabelling (DDPG on the sparse reward)", {"strategy": GoalStrategy.NONE}, CYCLE_TARGETS),
    Variant("no-normalisation", "the preset, without input normalisation", {"normalize": False}, CYCLE_TARGETS),
    Variant("timeouts-terminal", "the preset, time limits treated as terminal", {"terminal_on_timeout": True},
            CYCLE_TARGETS),
    Variant("no-target-clip", "the preset, critic targets not clipped", {"clip_return": False}, CYCLE_TARGETS),
    Variant("no-random-actions", "the preset, without random actions", {"random_eps": 0.0}, CYCLE_TARGETS),
    Variant("no-grasped-starts", "the preset, no episode starts grasped", {"grasped_start_prob": 0.0}, CYCLE_TARGETS),
    Variant("no-action-penalty", "the preset, without the action penalty", {"action_l2": 0.0}, CYCLE_TARGETS),
    Variant("report-networks", "the preset, with the report's 400-300 networks and weight decay",
            {"networks": "paper", "hidden_sizes": (400, 300), "critic_weight_decay": 0.01}, CYCLE_TARGETS),
    # report-networks' two halves apart: the DDPG paper's 400-300 layout, and the critic's weight decay
    Variant("paper-networks", "the preset, with the report's 400-300 networks, no weight decay",
            {"networks": "paper", "hidden_sizes": (400, 300)}, CYCLE_TARGETS),
    Variant("critic-weight-decay", "the preset, with the report's critic weight decay (0.01)",
            {"critic_weight_decay": 0.01}, CYCLE_TARGETS),
    Variant("moved-half", "half of each minibatch from episodes that moved the object", {"moved_share": 0.5},
            CYCLE_TARGETS),
    # the report's recipe read literally (config preset "report") and one of her_lab's ingredients added
    Variant("report", "the report's recipe, read literally", preset="report"),
    Variant("report+future", "report, with future goals (k = 4) for final", _FUTURE, "report"),
    Variant("report+grasped-starts", "report, half the training episodes grasped", {"grasped_start_prob": 0.5},
            "report"),
    Variant("report+normalisation", "report, with input normalisation", {"normalize": True}, "report"),
    Variant("report+timeouts-not-terminal", "report, time limits not terminal", {"terminal_on_timeout": False},
            "report"),
    Variant("report+target-clip", "report, critic targets clipped", {"clip_return": True}, "report"),
    Variant("report+random-actions", "report, with random actions (random_eps 0.3)", {"random_eps": 0.3}, "report"),
    Variant("report+action-penalty", "report, with the action penalty (action_l2 1)", {"action_l2": 1.0}, "report"),
    Variant("report+her-networks", "report, 3x256 networks without weight decay",
            {"networks": "mlp", "hidden_sizes": (256, 256, 256), "critic_weight_decay": 0.0}, "report"),
    Variant("report+gamma-0.98", "report, gamma 0.98 for 0.99", {"gamma": 0.98}, "report"),
    Variant("report+large-batches", "report, batches of 2048 for 128", {"batch_size": 2048}, "report"),
    # two of her_lab's ingredients that notebook 4's counts pair: grasped starts put the block in
    # the air, and `future` turns far more of those moments into goals than `final` does
    Variant("report+grasped-starts+future", "report, grasped starts and future (k = 4)",
            {"grasped_start_prob": 0.5, **_FUTURE}, "report"),
    # the four ingredients without which her_lab's recipe failed, added to the report's together:
    # is the set sufficient, with the report's `final` and with `future`?
    Variant("report+four", "report, with normalisation, 3x256 networks, grasped starts, non-terminal time limits",
            _FOUR, "report"),
    Variant("report+four+future", "report+four, with future goals (k = 4)", {**_FOUR, **_FUTURE}, "report"),
    # cheaper updates for the same recipe: smaller batches (and more of them), or narrower networks
    Variant("batch-1024", "the preset, batches of 1024 for 2048", {"batch_size": 1024}, CYCLE_TARGETS),
    Variant("batch-512-updates-80", "the preset, 80 updates of batch 512 per cycle for 40 of 2048",
            {"batch_size": 512, "n_batches": 80}, CYCLE_TARGETS),
    Variant("networks-2x256", "the preset, with 2x256 networks for 3x256", {"hidden_sizes": (256, 256)}, CYCLE_TARGETS),
    # faster value propagation for the same compute: the targets follow the critic more often
    Variant("targets-every-8", "the preset, targets updated after every 8th update (5 per cycle, not 1)",
            {"target_update_every": 8}, CYCLE_TARGETS),
    Variant("targets-every-2", "the preset, targets updated after every 2nd update (20 per cycle, not 1)",
            {"target_update_every": 2}, CYCLE_TARGETS),
    Variant("targets-every-1", "the preset, targets updated after every update (40 per cycle, not 1)",
            {"target_update_every": 1}, CYCLE_TARGETS),
    # both levers benchmarks/RESULTS.md's epoch floor names: fewer env steps and half the matmuls
    Variant("targets-every-2-batch-1024", "targets-every-2, with batches of 1024 for 2048",
            {"target_update_every": 2, "batch_size": 1024}, CYCLE_TARGETS),
    Variant("targets-every-1-batch-1024", "targets updated after every update, with batches of 1024 for 2048",
            {"target_update_every": 1, "batch_size": 1024}, CYCLE_TARGETS),
    Variant("targets-every-2-updates-20", "targets-every-2, with 20 updates per cycle for 40",
            {"target_update_every": 2, "n_batches": 20}, CYCLE_TARGETS),
    # cheaper matmuls for the same recipe: the updates' hidden layers in bfloat16 (her_lab.mixed_precision)
    Variant("bf16", "the preset, with the updates' hidden-layer matmuls in bfloat16", {"bf16_matmuls": True}),
)


# --------------------------------------------------------------------------- configs
def build_config(env_id: str, preset: str | None = None, changes: Mapping[str, Any] | None = None,
                 assignments: Sequence[str] = (), algo: str | None = None) -> HERConfig | DDPGConfig:
    """The named preset (default "fast") for ``env_id``, with ``changes`` (field: value) and then
    ``assignments`` ("field=value" text, as `--set` takes it) applied. ``algo`` is "her" or "ddpg"
    (default: by the env: goal envs train with HER). ExperimentError for an unknown preset or
    field, or a value out of its range."""
    if algo is None:
        from her_lab.envs import is_goal_env_id

        algo = "her" if is_goal_env_id(env_id) else "ddpg"
    try:
        cfg: HERConfig | DDPGConfig = (her_preset(env_id, preset or "fast") if algo == "her"
                                       else ddpg_preset(preset or "fast"))
    except KeyError as err:
        raise ExperimentError(err.args[0]) from None
    cfg = replace_fields(cfg, dict(changes or {}))
    return replace_fields(cfg, parse_assignments(cfg, assignments))


def replace_fields(cfg: Any, changes: dict[str, Any]) -> Any:
    """``cfg.replace(**changes)``, with an unknown field or a value out of range as ExperimentError."""
    if not changes:
        return cfg
    fields = {f.name for f in dataclasses.fields(cfg)}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ExperimentError(f"{type(cfg).__name__} has no field {', '.join(unknown)}; fields: {sorted(fields)}")
    try:
        return cfg.replace(**changes)
    except ValueError as err:
        raise ExperimentError(str(err)) from None


def parse_assignments(cfg: Any, assignments: Sequence[str]) -> dict[str, Any]:
    """``["field=value", ...]`` as {field: value}, each value parsed as the field's current type."""
    fields = {f.name for f in dataclasses.fields(cfg)}
    changes = {}
    for text in assignments:
        name, sep, raw = text.partition("=")
        if not sep or name not in fields:
            raise ExperimentError(f"--set {text!r}: expected FIELD=VALUE with FIELD one of {sorted(fields)}")
        current = getattr(cfg, name)
        try:
            if isinstance(current, bool):
                value: Any = {"true": True, "false": False, "1": True, "0": False}[raw.lower()]
            elif isinstance(current, tuple):
                value = tuple(int(x) for x in raw.split(","))
            elif isinstance(current, enum.Enum):
                value = type(current).parse(raw)  # GoalStrategy, NoiseKind: the error names the choices
            else:
                value = type(current)(raw)
        except ValueError as err:
            if isinstance(current, enum.Enum):
                raise ExperimentError(f"--set {text!r}: {err}") from None
            raise ExperimentError(f"--set {text!r}: {raw!r} is not a valid {type(current).__name__}") from None
        except KeyError:
            raise ExperimentError(f"--set {text!r}: {raw!r} is not a valid {type(current).__name__}") from None
        changes[name] = value
    return changes


def field_text(value: Any) -> str:
    """A config value as `--set` reads it back (``parse_assignments``' inverse)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def changed_fields(cfg: Any, base: Any) -> dict[str, Any]:
    """The fields where ``cfg`` differs from ``base``, in the dataclass's order."""
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)
            if getattr(cfg, f.name) != getattr(base, f.name)}


__all__ = ["VARIANTS", "ExperimentError", "Variant", "build_config", "changed_fields", "field_text",
           "parse_assignments", "replace_fields"]
