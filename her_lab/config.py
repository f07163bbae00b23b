"""Every number of every algorithm, in one place.

One dataclass per algorithm (``DDPGConfig`` for section 1.1 of the report, ``HERConfig``
for section 1.2), each field documented, and named presets instead of magic numbers in
the code. ``preset(env_id, name)`` is the one way the CLI, the notebooks and the tests
get a configuration.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from typing import Any

from her_lab.her import GoalStrategy, relabel_probability
from her_lab.noise import NoiseKind


def _check_ranges(cfg: Any, rules: dict[str, tuple[float, float, str]]) -> None:
    """Raise ValueError naming the first field outside its range: {field: (low, high, how)},
    ``how`` one of "[]", "[)", "(]", "()" for the ends that are allowed."""
    for name, (low, high, how) in rules.items():
        value = getattr(cfg, name)
        above = value >= low if how[0] == "[" else value > low
        below = value <= high if how[1] == "]" else value < high
        if not (above and below):
            raise ValueError(f"{name} must be in {how[0]}{low:g}, {high:g}{how[1]}, got {value}")


_POSITIVE = (1, float("inf"), "[)")


@dataclass(frozen=True)
class DDPGConfig:
    """DDPG (report Figure 1.1) on a plain gymnasium env such as Pendulum-v1."""

    # --- networks (report section 1.3) ---
    hidden_sizes: tuple[int, int] = (400, 300)
    """Two hidden layers; the action enters the critic at the second one."""
    actor_lr: float = 1e-4
    """Adam learning rate of the actor mu(s)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic Q(s, a)."""
    critic_weight_decay: float = 1e-2
    """L2 weight decay on the critic's parameters."""
    final_layer_init: float = 3e-3
    """Final layers start in U(-x, x) so first actions and values are near zero."""
    # --- the algorithm ---
    gamma: float = 0.99
    """Discount factor, in [0, 1)."""
    tau: float = 1e-3
    """Soft target update rate: theta' <- tau * theta + (1 - tau) * theta'."""
    batch_size: int = 64
    """Minibatch size N of each update."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity R, in transitions."""
    learning_starts: int = 1_000
    """Uniform random actions (and no updates) for this many first steps."""
    updates_per_step: int = 1
    """Gradient steps per environment step (Figure 1.1 does one)."""
    # --- exploration (report section 1.1.3) ---
    noise: NoiseKind = NoiseKind.OU
    """Ornstein-Uhlenbeck (the paper) or Gaussian (the report's isOUNoise flag)."""
    noise_sigma: float = 0.2
    """Noise scale, as a fraction of the action range's half-width."""
    ou_theta: float = 0.15
    """Mean reversion rate of the OU process."""
    # --- plumbing ---
    total_steps: int = 40_000
    """Environment steps to train for (200 Pendulum episodes)."""
    eval_every: int = 2_000
    """Run deterministic evaluation episodes every this many steps."""
    eval_episodes: int = 10
    """Deterministic episodes per evaluation."""
    torch_threads: int = 1
    """torch.set_num_threads for the learner (small nets gain nothing from a second thread)."""

    def __post_init__(self) -> None:
        if len(self.hidden_sizes) != 2 or min(self.hidden_sizes) < 1:
            raise ValueError(f"hidden_sizes must be two positive widths (the DDPG paper's networks), "
                             f"e.g. 400,300; got {self.hidden_sizes}")
        _check_ranges(self, {"gamma": (0, 1, "[)"), "tau": (0, 1, "(]"), "batch_size": _POSITIVE,
                             "buffer_size": _POSITIVE, "total_steps": _POSITIVE, "eval_every": _POSITIVE,
                             "eval_episodes": _POSITIVE, "torch_threads": _POSITIVE,
                             "learning_starts": (0, float("inf"), "[)"), "updates_per_step": _POSITIVE})

    def replace(self, **changes: Any) -> "DDPGConfig":
        return dataclasses.replace(self, **changes)


# How a cycle's training episodes are seeded (train_her): round i of a cycle resets its N envs
# with the cycle's seed + 7 i + j (j < N), and cycles are 97 seeds apart. A layout of several
# rounds must keep every episode's seed its own: N <= 7 and 7 (rounds - 1) + N <= 97.
ROUND_SEED_STRIDE = 7
CYCLE_SEED_STRIDE = 97


@dataclass(frozen=True)
class HERConfig:
    """DDPG + HER (report Figure 1.2) on a goal env such as FetchPickAndPlace-v4."""

    # --- networks ---
    hidden_sizes: tuple[int, ...] = (256, 256, 256)
    """Hidden layers of both actor and critic; inputs are observation || goal."""
    networks: str = "mlp"
    """"mlp": plain MLPs on s || g (|| a), as in the HER paper; "paper": the DDPG paper's
    two-layer networks (``networks.PaperActor``/``PaperCritic``: the action joins the critic
    at its second layer, fan-in init), with two ``hidden_sizes``."""
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    critic_weight_decay: float = 0.0
    """L2 weight decay on the critic (the DDPG paper's 1e-2; HER uses none)."""
    # --- the algorithm ---
    gamma: float = 0.98
    """Discount; with ``clip_return``, critic targets are clipped to [-1/(1-gamma), 0]."""
    polyak: float = 0.95
    """Target update theta' <- polyak * theta' + (1 - polyak) * theta, once per cycle (or as
    ``target_update_every`` says)."""
    target_update_every: int = 0
    """0: update the targets once per cycle (the HER paper); n > 0: after every n-th
    optimisation step instead (Stable-Baselines3 style), with the same ``polyak``."""
    batch_size: int = 256
    buffer_size: int = 1_000_000
    """Episode buffer capacity, in transitions (episodes x T)."""
    action_l2: float = 1.0
    """Weight of the penalty on the squared (normalised) actions in the actor loss."""
    clip_return: bool = True
    """Clip critic targets to [-1/(1-gamma), 0], the range of a -1/0 reward."""
    # --- hindsight (report section 1.2) ---
    strategy: GoalStrategy = GoalStrategy.FUTURE
    """Goal strategy (``her.GoalStrategy``); a name such as "final" is taken too."""
    k: int = 4
    """Extra goals per transition: a sample is relabelled with probability 1 - 1/(1+k)."""
    moved_share: float = 0.0
    """Share of each minibatch drawn from the episodes whose achieved goal (the object) moved
    5 cm or more; 0 samples episodes uniformly, as the HER paper does. A simple prioritised
    replay in the spirit of energy-based prioritisation (Zhao & Tresp, 2018)."""
    # --- normalisation ---
    normalize: bool = True
    """Running mean/std normalisation of observations and goals."""
    norm_clip: float = 5.0
    """Normalised inputs are clipped to [-norm_clip, norm_clip]."""
    obs_clip: float = 200.0
    """Raw observations and goals are clipped to +-obs_clip before normalising."""
    norm_eps: float = 0.01
    """Smallest standard deviation the normaliser divides by."""
    # --- exploration ---
    random_eps: float = 0.3
    """Probability of a uniform random action in training episodes."""
    noise_eps: float = 0.2
    """Std of Gaussian action noise, as a fraction of the action bound."""
    grasped_start_prob: float = 0.0
    """Fraction of training episodes that start with the object already grasped
    (the HER paper does this for pick-and-place); test episodes never do."""
    # --- the loop: epochs -> cycles -> episodes, then n_batches updates ---
    epochs: int = 50
    cycles: int = 50
    """Cycles per epoch."""
    episodes_per_cycle: int = 2
    """Episodes collected per cycle, spread over the parallel workers."""
    n_batches: int = 40
    """Optimisation steps per cycle."""
    workers: int = 2
    """Processes stepping envs (``her_lab.env_pool``), the learner's own included: it steps
    one block of envs while workers - 1 worker processes step the others; 1 steps them all
    in the learner's process."""
    envs_per_worker: int = 1
    """Envs each worker steps in turn: a cycle's episodes are collected in rounds of
    workers x envs_per_worker episodes. More envs per worker, fewer pipe round trips per env
    step (benchmarks/RESULTS.md, Performance). 0, as in the tuned presets: all of a cycle's
    episodes in one round (episodes_per_cycle / workers envs per worker)."""
    test_episodes: int = 20
    """Deterministic test episodes after every epoch."""
    terminal_on_timeout: bool = False
    """Ablation only: wrongly treat the last step of each episode as terminal."""
    torch_threads: int = 2
    # --- speed-ups: the same algorithm, faster (the tuned presets turn fetch_lookups on) ---
    bf16_matmuls: bool = False
    """Mixed precision for the updates (``mixed_precision.BF16MatmulDDPG``): the hidden layers'
    matmuls in bfloat16; first and last layers, weights, losses and Adam in float32. Off by
    default: its rounding changes what is learned (on the PickAndPlace preset, cheaper epochs
    but more env steps to 0.9), and CPUs without AVX512-BF16 or AMX run it slower than
    float32 (benchmarks/RESULTS.md, Performance)."""
    fetch_lookups: bool = False
    """Fetch envs whose gymnasium-robotics helpers look each name up once
    (``her_lab.fetch_lookups``): bit-identical episodes, more env steps/s
    (benchmarks/RESULTS.md, Performance); an env it cannot stand in for is an error."""

    def __post_init__(self) -> None:
        # a name ("future", from the CLI or an older config.json) becomes the enum; an unknown one raises
        object.__setattr__(self, "strategy", GoalStrategy.parse(self.strategy))
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ValueError(f"hidden_sizes must be one or more positive widths, e.g. 256,256,256; got {self.hidden_sizes}")
        if self.networks not in ("mlp", "paper"):
            raise ValueError(f"networks must be 'mlp' or 'paper', got {self.networks!r}")
        if self.networks == "paper" and len(self.hidden_sizes) != 2:
            raise ValueError(f"networks='paper' has two hidden layers, e.g. hidden_sizes=400,300; got {self.hidden_sizes}")
        _check_ranges(self, {"gamma": (0, 1, "[)"), "polyak": (0, 1, "[]"), "k": (0, float("inf"), "[)"),
                             "batch_size": _POSITIVE, "buffer_size": _POSITIVE, "epochs": _POSITIVE,
                             "cycles": _POSITIVE, "episodes_per_cycle": _POSITIVE, "n_batches": _POSITIVE,
                             "workers": _POSITIVE, "test_episodes": _POSITIVE, "torch_threads": _POSITIVE,
                             "random_eps": (0, 1, "[]"), "grasped_start_prob": (0, 1, "[]"),
                             "critic_weight_decay": (0, float("inf"), "[)"), "moved_share": (0, 1, "[]"),
                             "target_update_every": (0, float("inf"), "[)")})
        if self.episodes_per_cycle % self.workers:
            raise ValueError(
                f"episodes_per_cycle ({self.episodes_per_cycle}) must be a multiple of "
                f"workers ({self.workers}): each worker runs the same number of episodes"
            )
        if self.envs_per_worker < 0 or self.episodes_per_cycle % self.num_envs:
            raise ValueError(
                f"episodes_per_cycle ({self.episodes_per_cycle}) must be a multiple of workers x "
                f"envs_per_worker ({self.workers} x {self.envs_per_worker}): every env runs the same "
                "number of episodes (envs_per_worker=0 collects a cycle in one round)"
            )
        rounds, n = self.episodes_per_cycle // self.num_envs, self.num_envs
        if rounds > 1 and (n > ROUND_SEED_STRIDE or ROUND_SEED_STRIDE * (rounds - 1) + n > CYCLE_SEED_STRIDE):
            raise ValueError(
                f"{rounds} rounds of {n} envs per cycle would start some training episodes from the "
                f"same seed (round i resets with the cycle's seed + {ROUND_SEED_STRIDE} i, cycles are "
                f"{CYCLE_SEED_STRIDE} apart): collect the cycle in one round (envs_per_worker=0) or in "
                f"rounds of at most {ROUND_SEED_STRIDE} envs"
            )

    @property
    def num_envs(self) -> int:
        """Envs stepped together: one round of a cycle's episodes."""
        per_worker = self.envs_per_worker or self.episodes_per_cycle // self.workers
        return self.workers * per_worker

    @property
    def relabel_probability(self) -> float:
        """1 - 1/(1+k): the share of sampled transitions that get a hindsight goal."""
        return relabel_probability(self.strategy, self.k)

    def replace(self, **changes: Any) -> "HERConfig":
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------- presets
DDPG_PRESETS: dict[str, DDPGConfig] = {
    # The report's section 1.3, i.e. the DDPG paper's numbers.
    "paper": DDPGConfig(),
    # Tuned for wall-clock on Pendulum: bigger steps, faster targets, Gaussian noise.
    "fast": DDPGConfig(
        hidden_sizes=(256, 256),
        actor_lr=1e-3,
        critic_lr=1e-3,
        critic_weight_decay=0.0,
        tau=5e-3,
        batch_size=256,
        learning_starts=1_000,
        noise=NoiseKind.GAUSSIAN,
        noise_sigma=0.1,
        total_steps=15_000,
        eval_every=1_000,
    ),
}

# The HER paper's appendix A (the report's section 1.3 quotes its loop): 200 epochs of 50
# cycles of 16 episodes and 40 updates of batch 128, polyak 0.95, 3x64 networks, a random
# action in 20% of the steps, otherwise Gaussian noise of 5% of the action range (0.1 of
# the bound). Its 8 threads are her_lab's 2 workers here.
_PAPER_HER = HERConfig(batch_size=128, cycles=50, episodes_per_cycle=16, n_batches=40, polyak=0.95, epochs=200,
                       workers=2, hidden_sizes=(64, 64, 64), random_eps=0.2, noise_eps=0.1)
HER_PRESETS: dict[str, HERConfig] = {
    "paper": _PAPER_HER,
    # OpenAI baselines' her defaults (one worker's share).
    "baselines": HERConfig(),
    # The report's recipe, read literally, at her_lab's budget (70 epochs of 10 cycles of
    # 16 episodes: 560k steps, her_lab's PickAndPlace test schedule). From the report: its
    # HER loop (the "paper" preset's: 16 episodes and 40 updates of batch 128 per cycle,
    # targets updated once per cycle with 0.95, Adam 1e-3, a 1e6 buffer), the `final`
    # strategy with one extra goal (k = 1: half of the samples relabelled with ag_T), and
    # its DDPG section's networks (400-300, the action at the critic's second layer, critic
    # weight decay 1e-2, gamma 0.99). Assumed, because the report does not say, with the
    # plain choice of its time: no input normalisation, time limits terminal (the old
    # single `done` flag), no target clipping, no random actions, no action penalty, no
    # grasped starts, and Gaussian noise 0.2 (the report implements both OU and Gaussian).
    "report": _PAPER_HER.replace(
        cycles=10, epochs=70, envs_per_worker=0,  # her_lab's budget and test schedule, a cycle in one round
        fetch_lookups=True,  # the same episodes as the stock env, faster (as in the tuned presets)
        networks="paper", hidden_sizes=(400, 300), critic_weight_decay=1e-2, gamma=0.99,  # its DDPG section
        strategy=GoalStrategy.FINAL, k=1,  # "the chosen goal is the final one of each episode"
        normalize=False, terminal_on_timeout=True, clip_return=False, random_eps=0.0, action_l2=0.0,  # assumed
        noise_eps=0.2,  # assumed (OpenAI baselines' value, which the shipped report runs used)
    ),
}

# Tuned presets: many parallel episodes per cycle for data diversity (DESIGN.md), large
# batches because a big matmul is cheaper per sample on a CPU than many small ones.
_FAST_HER = HERConfig(
    fetch_lookups=True,  # the same episodes, more env steps/s (her_lab.fetch_lookups)
    episodes_per_cycle=16,
    envs_per_worker=0,  # all of a cycle's episodes in one round (16 on 2 workers: 8 each)
    n_batches=40,
    batch_size=2048,
    cycles=10,
    epochs=100,
    test_episodes=20,
)
HER_TUNED: dict[str, HERConfig] = {
    # Reach is learned once the critic gets enough updates per env step: 40 per cycle of 2
    # episodes (20 per episode). It needs no big networks: on a CPU an update of batch 256
    # on 2x128 costs less than half of one on 3x256. 10 epochs: 10k env steps.
    "FetchReach-v4": _FAST_HER.replace(
        episodes_per_cycle=2, cycles=10, n_batches=40, batch_size=256, hidden_sizes=(128, 128), epochs=10,
        random_eps=0.2,
    ),
    # Push has no grasped-start shortcut, so its values must propagate through the critic
    # alone: 4 episodes per cycle (4x more target updates per env step than PickAndPlace's
    # 16) with batches of 512. Early on the arm moves the block in about one training
    # episode in ten, and only those episodes have rewards that depend on the actions, so
    # half of every minibatch is drawn from them (moved_share). 50 epochs: 400k env steps.
    "FetchPush-v4": _FAST_HER.replace(episodes_per_cycle=4, batch_size=512, cycles=40, epochs=50, moved_share=0.5),
    # PickAndPlace: half of the training episodes start with the block in the gripper (as the
    # HER paper's did), so the values of lifting reach the critic before any grasp is learned;
    # the targets follow the critic after every update (polyak 0.95 each time, not once per
    # cycle), so a value reaches the states before it in fewer env steps. 44 epochs: 352k.
    "FetchPickAndPlace-v4": _FAST_HER.replace(epochs=44, grasped_start_prob=0.5, target_update_every=1),
}

# The tuned presets with the targets updated once per cycle, as the HER paper does. For
# PickAndPlace it is the recipe notebook 5's removals were measured against (70 epochs:
# 560k env steps); Reach and Push are tuned that way.
HER_CYCLE_TARGETS: dict[str, HERConfig] = {
    **HER_TUNED,
    "FetchPickAndPlace-v4": HER_TUNED["FetchPickAndPlace-v4"].replace(epochs=70, target_update_every=0),
}


def ddpg_preset(name: str) -> DDPGConfig:
    """The DDPG preset called ``name`` ("paper" or "fast")."""
    if name not in DDPG_PRESETS:
        raise KeyError(f"unknown DDPG preset {name!r}; choose one of {sorted(DDPG_PRESETS)}")
    return DDPG_PRESETS[name]


TUNED_PRESETS: dict[str, dict[str, HERConfig]] = {"fast": HER_TUNED, "cycle-targets": HER_CYCLE_TARGETS}
"""The presets tuned per task, by name."""


def her_preset(env_id: str, name: str = "fast") -> HERConfig:
    """The HER preset called ``name``: "fast" (tuned per task), "cycle-targets" (tuned per
    task, targets updated once per cycle), "paper", "baselines" or "report" (the report's
    recipe read literally, with its assumptions named)."""
    if name in TUNED_PRESETS:
        if env_id not in TUNED_PRESETS[name]:
            raise KeyError(f"no tuned preset for {env_id!r}; tuned: {sorted(TUNED_PRESETS[name])}")
        return TUNED_PRESETS[name][env_id]
    if name not in HER_PRESETS:
        choices = sorted([*HER_PRESETS, *TUNED_PRESETS])
        raise KeyError(f"unknown HER preset {name!r}; choose one of {choices}")
    return HER_PRESETS[name]


def config_to_dict(cfg: DDPGConfig | HERConfig) -> dict[str, Any]:
    """JSON-friendly dict of a config (enums as their values, tuples as lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        out[f.name] = v.value if isinstance(v, enum.Enum) else list(v) if isinstance(v, tuple) else v
    return out


def config_from_dict(kind: str, data: dict[str, Any]) -> DDPGConfig | HERConfig:
    """Inverse of ``config_to_dict``; ``kind`` is "ddpg" or "her"."""
    cls = DDPGConfig if kind == "ddpg" else HERConfig
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"config has unknown fields {sorted(unknown)} for {cls.__name__}")
    kwargs = dict(data)
    if "hidden_sizes" in kwargs:
        kwargs["hidden_sizes"] = tuple(kwargs["hidden_sizes"])
    if "noise" in kwargs:
        kwargs["noise"] = NoiseKind(kwargs["noise"])
    if "strategy" in kwargs:
        kwargs["strategy"] = GoalStrategy.parse(kwargs["strategy"])
    return cls(**kwargs)


__all__ = [
    "DDPGConfig",
    "HERConfig",
    "ddpg_preset",
    "her_preset",
    "config_to_dict",
    "config_from_dict",
]
