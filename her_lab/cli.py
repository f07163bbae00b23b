"""The ``her-lab`` command: train, eval, record, view and sweep, thin over the library."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shlex
import socket
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad input: printed as one line with what to do, exit code 2."""


def _positive(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _nonnegative(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _port(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port number in 1-65535, got {value}")
    return value


def _host(text: str) -> str:
    """An address of this machine to serve on: viser waits forever on any other."""
    try:
        family, _, _, _, address = socket.getaddrinfo(text, None, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.bind((address[0], 0))
    except OSError as err:  # (socket.gaierror, for a name that does not resolve, is one too)
        raise argparse.ArgumentTypeError(
            f"cannot serve on {text!r} ({err.strerror or err}); use one of this machine's own addresses: "
            "127.0.0.1 (this machine only) or 0.0.0.0 (every network interface)") from None
    return text


def build_parser() -> argparse.ArgumentParser:
    from her_lab.her import GoalStrategy

    parser = argparse.ArgumentParser(prog="her-lab", description="DDPG + Hindsight Experience Replay, to learn and to debug.")
    sub = parser.add_subparsers(dest="command", required=True)

    train = sub.add_parser("train", help="train DDPG (Pendulum-v1) or DDPG + HER (Fetch tasks)")
    train.add_argument("env_id", help="Pendulum-v1, FetchReach-v4, FetchPush-v4 or FetchPickAndPlace-v4")
    train.add_argument("--preset", default=None, help="DDPG: fast|paper; HER: fast|cycle-targets|paper|baselines|report (default fast; cycle-targets: "
                       "fast with the targets updated once per cycle; report: the report's recipe, read literally)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--run-dir", type=Path, default=None, help="default runs/ENV_ID-seedS")
    train.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its checkpoint")
    train.add_argument("--force", action="store_true", help="overwrite a non-empty --run-dir")
    train.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    train.add_argument("--no-progress", action="store_true", help="no progress bar: one line per epoch (HER) or evaluation (DDPG)")
    train.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                       help="override any config field, e.g. --set batch_size=512 (repeatable)")
    ddpg = train.add_argument_group("DDPG only")
    ddpg.add_argument("--steps", type=_positive, default=None, help="environment steps to train for")
    ddpg.add_argument("--noise", choices=("ou", "gaussian"), default=None)
    her = train.add_argument_group("HER only")
    her.add_argument("--strategy", type=GoalStrategy, choices=list(GoalStrategy), default=None)
    her.add_argument("--k", type=_nonnegative, default=None, help="hindsight goals per transition")
    her.add_argument("--epochs", type=_positive, default=None)
    her.add_argument("--cycles", type=_positive, default=None, help="cycles per epoch")
    her.add_argument("--workers", type=_positive, default=None,
                     help="processes stepping envs, this one included; episodes per cycle scale with them (--set workers=W does not)")
    her.add_argument("--no-normalize", action="store_true", help="ablation: no observation/goal normalisation")
    her.add_argument("--no-target-clip", action="store_true", help="ablation: no critic target clipping")
    her.add_argument("--terminal-timeouts", action="store_true", help="ablation: treat time limits as terminal")

    ev = sub.add_parser("eval", help="evaluate a checkpoint with its deterministic policy")
    ev.add_argument("checkpoint", type=Path)
    ev.add_argument("--episodes", type=_positive, default=10)
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.add_argument("--workers", type=_positive, default=2)

    rec = sub.add_parser("record", help="record replayable Fetch episodes (for the viewer and notebooks)")
    rec.add_argument("policy", help="a checkpoint path, 'random' or 'zero'")
    rec.add_argument("--env", dest="env_id", default=None, help="env id (needed for random/zero)")
    rec.add_argument("--episodes", type=_positive, default=5)
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--out", type=Path, required=True, help="the .npz file to write")

    view = sub.add_parser("view", help="replay episodes in the browser (viser 3D view)")
    view.add_argument("source", nargs="+", metavar="SOURCE",
                      help="a checkpoint (episodes are recorded first), a recording .npz, a run's "
                           "resume_state-NNNN.pt (its checkpoint's episodes, with the buffer's goals), a run "
                           "directory (follow the training run, replaying each new epoch's agent), or two "
                           "checkpoints A.pt B.pt: both agents on the same episodes, side by side")
    view.add_argument("--buffer", action="store_true",
                      help="open with the buffer's goals shown (HER tab): a recording's own episodes, or the "
                           "replay buffer of a checkpoint's run (its resume state); on for a resume state")
    view.add_argument("--episodes", type=_positive, default=5, help="episodes to record from a checkpoint")
    view.add_argument("--seed", type=int, default=0)
    view.add_argument("--port", type=_port, default=8080, help="the next free port is taken if busy")
    view.add_argument("--host", type=_host, default="127.0.0.1",
                      help="the address to serve on: 127.0.0.1 (this machine only) or 0.0.0.0 (every interface)")
    view.add_argument("--export-html", type=Path, default=None, help="write a self-contained HTML replay and exit")
    view.add_argument("--export-video", type=Path, default=None, help="write a .gif/.mp4 of camera frames and exit")
    view.add_argument("--episode", type=int, default=0, help="the episode the exports show")

    sw = sub.add_parser("sweep", help="a grid of (variant, seed) training runs on Ray, with statistics over seeds",
                        description="Extra `her-lab train` flags for every run go after --, e.g. -- --set batch_size=512")
    sw.add_argument("env_id", help="FetchReach-v4, FetchPush-v4 or FetchPickAndPlace-v4")
    sw.add_argument("--variants", nargs="+", default=["default"], help="named changes to the preset (her_lab.experiment.VARIANTS)")
    sw.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    sw.add_argument("--epochs", type=_positive, default=None, help="the budget of every run (default: the preset's)")
    sw.add_argument("--out", type=Path, required=True, help="a folder: one run directory per (variant, seed)")
    sw.add_argument("--backend", choices=("ray", "serial"), default="ray",
                    help="ray: runs side by side as Ray tasks (default); serial: one after another, without Ray")
    sw.add_argument("--address", default=None, help="an existing Ray cluster (HOST:PORT or auto), the sweep run on one "
                                                    "of its nodes; default: a local Ray, one run per core")
    sw.add_argument("--cpus-per-run", type=_positive, default=1, help="env processes and torch threads of each run")
    sw.add_argument("--eval-episodes", type=_positive, default=100, help="test episodes of each final agent")
    sw.add_argument("--no-progress", action="store_true", help="one line per finished run instead of a bar")
    sw.add_argument("--summarise-only", action="store_true",
                    help="train nothing: rewrite OUT/summary.json and summary.png from the finished runs in OUT")
    return parser


def _device(name: str) -> str:
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise UsageError("--device cuda: no CUDA device is available; use --device cpu")
    return name


def _flag_changes(args: argparse.Namespace, base) -> dict:
    """The config fields `her-lab train`'s own flags set (``--set`` apart), given the preset ``base``."""
    from her_lab.config import HERConfig
    from her_lab.noise import NoiseKind

    changes: dict = {}
    if isinstance(base, HERConfig):
        for name in ("strategy", "k", "epochs", "cycles"):
            if getattr(args, name) is not None:
                changes[name] = getattr(args, name)
        if args.workers is not None:  # (more workers, more episodes per cycle: each keeps its share)
            changes["workers"] = args.workers
            changes["episodes_per_cycle"] = max(1, base.episodes_per_cycle // base.workers) * args.workers
        if args.no_normalize:
            changes["normalize"] = False
        if args.no_target_clip:
            changes["clip_return"] = False
        if args.terminal_timeouts:
            changes["terminal_on_timeout"] = True
        return changes
    if args.steps is not None:
        changes.update(total_steps=args.steps, eval_every=min(base.eval_every, args.steps))
    if args.noise is not None:
        changes["noise"] = NoiseKind.parse(args.noise)
    return changes


def train_config(args: argparse.Namespace):
    """The config `her-lab train` flags ask for: the preset, its flags' changes, then ``--set``
    (experiment.build_config: the one way from a preset to a config)."""
    from her_lab.experiment import ExperimentError, build_config

    try:
        base = build_config(args.env_id, args.preset)
        return build_config(args.env_id, args.preset, _flag_changes(args, base), args.set)
    except ExperimentError as err:
        raise UsageError(str(err)) from None


def cmd_train(args: argparse.Namespace) -> int:
    from her_lab import runs

    # Ctrl+C (and `kill -INT`, even of a background job) stops a run cleanly at the end of its
    # cycle, leaving the last checkpoint intact; a second Ctrl+C stops it at once.
    runs.install_ctrl_c_handler()
    from her_lab.envs import check_env_id, is_goal_env_id

    check_env_id(args.env_id)
    run_dir = args.run_dir or Path("runs") / f"{args.env_id}-seed{args.seed}"
    command = "her-lab " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["train"] else ""
    device = _device(args.device)
    if is_goal_env_id(args.env_id):
        if args.steps is not None or args.noise is not None:
            raise UsageError("--steps/--noise are DDPG options; HER runs are sized with --epochs")
        from her_lab.config import config_from_dict
        from her_lab.train_her import train_her

        cfg = train_config(args)
        resume = runs.prepare_run_dir(run_dir, args.resume, args.force)
        if resume:
            ckpt = runs.load_checkpoint(run_dir / runs.CHECKPOINT, args.env_id)
            saved = config_from_dict("her", ckpt["config"])
            cfg = saved.replace(epochs=args.epochs or saved.epochs)
        result = train_her(args.env_id, cfg, args.seed, run_dir, resume, not args.no_progress, device, command,
                           log_epochs=args.no_progress)
        last = result.metrics[-1] if result.metrics else {}
        if last:
            print(f"done: epoch {last['epoch']}, test success {last['test_success']:.2f}, "
                  f"{last['env_steps']:,} env steps, {last['wall_time']:.0f} s; run dir {run_dir}")
        return 0
    from her_lab.train_ddpg import train_ddpg

    if any(getattr(args, n) is not None for n in ("strategy", "k", "epochs", "cycles", "workers")):
        raise UsageError(f"--strategy/--k/--epochs/--cycles/--workers are HER options; {args.env_id} trains with DDPG")
    cfg = train_config(args)
    if args.resume:
        raise UsageError("--resume is for HER runs; a DDPG run takes minutes, start it again (--force)")
    runs.prepare_run_dir(run_dir, resume=False, force=args.force)
    result = train_ddpg(args.env_id, cfg, args.seed, run_dir, not args.no_progress, device, command,
                        log_evals=args.no_progress)
    print(f"done: final evaluation return {result.final_eval['mean_return']:.1f} "
          f"± {result.final_eval['std_return']:.1f}; run dir {run_dir}")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from her_lab.evaluate import evaluate_checkpoint

    result = evaluate_checkpoint(args.checkpoint, args.episodes, args.seed, workers=args.workers)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>14}: {value:.3f}" if isinstance(value, float) else f"{key:>14}: {value}")
    return 0


def _recording_and_agent(source: str, episodes: int, seed: int, env_id: str | None = None):
    """A Recording and, for a checkpoint, its agent (for the Q landscape and what-if).
    With ``env_id``, a source made on another env is a UsageError (before any recording)."""
    from her_lab.agents import load_goal_agent
    from her_lab.envs import is_goal_env_id
    from her_lab.record import Recording, record_episodes
    from her_lab.runs import load_checkpoint

    path = Path(source)
    if path.suffix == ".npz":
        rec = Recording.load(path)
        _check_env(env_id, rec.env_id, f"recording is of {rec.env_id}")
        return rec, None
    ckpt = load_checkpoint(path)
    _check_env(env_id, ckpt["env_id"], f"checkpoint is a {ckpt['env_id']} agent")
    if not is_goal_env_id(ckpt["env_id"]):
        raise UsageError(f"{path} is a {ckpt['env_id']} agent; the viewer replays Fetch (goal env) agents only")
    agent = load_goal_agent(ckpt)
    return record_episodes(agent, ckpt["env_id"], episodes, seed), agent


def _check_env(env_id: str | None, source_env_id: str, what_it_is: str) -> None:
    if env_id is not None and env_id != source_env_id:
        raise UsageError(f"--env {env_id}: this {what_it_is}; --env is for the random and zero policies (leave it out)")


def _check_out_file(path: Path) -> None:
    """Fail before the work, not after it, where ``path`` cannot be written (writes nothing)."""
    if path.is_dir():
        raise UsageError(f"--out {path} is a directory; give a file name such as {path / 'episodes.npz'}")
    existing = next(p for p in (path.parent, *path.parent.parents) if p.exists())  # (the root exists)
    if not existing.is_dir():
        raise UsageError(f"--out {path}: {existing} is a file, not a folder; choose another path")
    if not os.access(existing, os.W_OK):
        raise UsageError(f"--out {path}: {existing} is not writable; choose another path")


def cmd_record(args: argparse.Namespace) -> int:
    from her_lab.record import record_episodes

    _check_out_file(args.out)
    if args.policy in ("random", "zero"):
        if args.env_id is None:
            raise UsageError(f"--env is needed with the {args.policy!r} policy")
        rec = record_episodes(args.policy, args.env_id, args.episodes, args.seed)
    else:
        rec, _ = _recording_and_agent(args.policy, args.episodes, args.seed, env_id=args.env_id)
    out = rec.save(args.out)
    print(f"recorded {rec.n_episodes} episodes of {rec.env_id} (success {rec.success_at_end.mean():.2f}) to {out}")
    return 0


def _is_resume_state(path: Path) -> bool:
    from her_lab.runs import RESUME_STATES

    return path.suffix == ".pt" and path.match(RESUME_STATES)


def _buffer_file(source: Path) -> Path | None:
    """Where ``view --buffer`` reads stored episodes: the resume state itself, the one a
    checkpoint's run directory holds beside it, or None for a recording (its own episodes)."""
    from her_lab.runs import load_checkpoint

    if source.suffix == ".npz":
        return None
    if _is_resume_state(source):
        return source
    ckpt_path = source / "checkpoint.pt" if source.is_dir() else source
    state = load_checkpoint(ckpt_path)["progress"].get("resume_state")
    if state is None or not (ckpt_path.parent / state).exists():
        raise UsageError(f"--buffer: no replay buffer beside {ckpt_path} (a shipped checkpoint carries none); "
                         "give a run directory's checkpoint.pt or resume_state-NNNN.pt, or a recording .npz")
    return ckpt_path.parent / state


def _comparison(sources: list[str], episodes: int, seed: int):
    """Recordings of two checkpoints on the same episodes, agent A, and the two labels."""
    from her_lab.agents import load_goal_agent
    from her_lab.envs import is_goal_env_id
    from her_lab.record import record_pair
    from her_lab.runs import load_checkpoint

    paths = [Path(s) for s in sources]
    for path in paths:
        if path.suffix == ".npz":
            raise UsageError(f"{path} is a recording; `her-lab view A.pt B.pt` compares two checkpoints, "
                             "recording both on the same episodes (give the .pt files)")
    ckpts = [load_checkpoint(path) for path in paths]
    envs = [c["env_id"] for c in ckpts]
    if envs[0] != envs[1]:
        raise UsageError(f"{paths[0]} is a {envs[0]} agent and {paths[1]} a {envs[1]} agent; "
                         "compare two agents of the same env")
    if not is_goal_env_id(envs[0]):
        raise UsageError(f"{paths[0]} is a {envs[0]} agent; the viewer replays Fetch (goal env) agents only")
    agents = [load_goal_agent(c) for c in ckpts]
    a, b = record_pair(agents[0], agents[1], envs[0], episodes, seed)
    a.source, b.source = (f"checkpoint:{path}" for path in paths)
    return a, b, agents[0], _short_names(paths)


def _short_names(paths: list[Path]) -> tuple[str, str]:
    """The file names, or as many trailing folders as tell two paths apart (run1/checkpoint.pt)."""
    a, b = paths[0].resolve().parts, paths[1].resolve().parts
    n = 1
    while n < min(len(a), len(b)) and a[-n:] == b[-n:] and a != b:
        n += 1
    return "/".join(a[-n:]), "/".join(b[-n:])


def cmd_view(args: argparse.Namespace) -> int:
    if len(args.source) > 2:
        raise UsageError(f"{len(args.source)} sources: give one (a checkpoint, a recording or a run directory) "
                         "or two checkpoints to compare")
    if len(args.source) == 2:
        if args.buffer:
            raise UsageError("--buffer shows one run's buffer: give one source")
        return _view_two(args)
    from her_lab.goal_clouds import load_stored_episodes
    from her_lab.runs import CHECKPOINT

    source = Path(args.source[0])
    if source.is_dir() and not args.buffer:
        return _follow_run(args, source)
    with_buffer = args.buffer or _is_resume_state(source)
    if with_buffer and (args.export_html or args.export_video):
        raise UsageError("the buffer's goals are shown by the live viewer only: leave out --export-html/--export-video "
                         "or view a checkpoint or recording")
    buffer_file = _buffer_file(source) if with_buffer else None
    buffer = load_stored_episodes(buffer_file) if buffer_file is not None else None  # (checked before recording)
    if _is_resume_state(source) and not (source.parent / CHECKPOINT).exists():
        raise UsageError(f"no {CHECKPOINT} beside {source} to record the run's episodes with; "
                         "keep the resume state in its run directory")
    episodes_from = str(source.parent / CHECKPOINT) if _is_resume_state(source) else str(source)
    rec, agent = _recording_and_agent(episodes_from, args.episodes, args.seed)
    from her_lab.viewer import ReplayViewer, export_html, export_video

    if args.export_html or args.export_video:
        try:
            rec.episode(args.episode)  # (the exports check it too, but only after starting their work)
        except IndexError as err:
            raise UsageError(f"--{err}") from None
        if args.export_html:
            print(f"wrote {export_html(rec, args.export_html, episode=args.episode)}")
        if args.export_video:
            print(f"wrote {export_video(rec, args.export_video, episode=args.episode)}")
        return 0
    viewer = ReplayViewer(rec, agent=agent, port=args.port, host=args.host, buffer=buffer).start()
    if with_buffer:
        viewer.show_buffer_goals(True)
        print(f"her_lab viewer: buffer goals of {viewer.buffer_episodes.source} (HER tab, Buffer goals)")
    if source.suffix == ".npz":
        viewer.watch(source)  # re-record to the same file and the browser follows
    # (start() has printed the URL)
    episodes = f"{rec.n_episodes} episode{'s' if rec.n_episodes != 1 else ''}"
    print(f"her_lab viewer: {episodes} of {rec.env_id}; Ctrl+C to stop", flush=True)
    viewer.serve_forever()
    return 0


def _follow_run(args: argparse.Namespace, run_dir: Path) -> int:
    """`her-lab view RUN_DIR`: replay each new epoch's agent of a training run as it learns."""

    import torch

    from her_lab.envs import is_goal_env_id
    from her_lab.runs import CHECKPOINT, run_env_id
    from her_lab.viewer import ReplayViewer
    from her_lab.viewer.follow import RunFollower, check_run_dir, replay_epoch
    from her_lab.viewer.watch import wait_for_file

    try:
        check_run_dir(run_dir)
    except ValueError as err:
        raise UsageError(str(err)) from None
    if args.export_html or args.export_video:
        raise UsageError(f"--export-html and --export-video replay one agent: give {run_dir / CHECKPOINT}")
    env_id = run_env_id(run_dir)
    if env_id is not None and not is_goal_env_id(env_id):
        raise UsageError(f"{run_dir} is a {env_id} run; the viewer replays Fetch (goal env) agents only")
    os.nice(10)  # the training run comes first on the cores
    torch.set_num_threads(1)
    checkpoint = run_dir / CHECKPOINT
    if not checkpoint.exists():
        print(f"her_lab viewer: waiting for {checkpoint} (written at the end of the run's first epoch)", flush=True)
        wait_for_file(checkpoint)
    replay = replay_epoch(run_dir, args.episodes, args.seed)
    viewer = ReplayViewer(replay.recording, agent=replay.agent, port=args.port, host=args.host).start()
    follower = RunFollower(viewer, run_dir, args.episodes, args.seed)
    follower.show(replay)
    follower.start()
    print(f"her_lab viewer: following {run_dir} from epoch {replay.epoch}: each new epoch's agent on the same "
          f"{args.episodes} goals; Ctrl+C to stop", flush=True)
    try:
        viewer.serve_forever()
    finally:
        follower.stop()
    return 0


def _view_two(args: argparse.Namespace) -> int:
    """`her-lab view A.pt B.pt`: both agents on the same episodes, side by side."""
    if args.export_html or args.export_video:
        raise UsageError("--export-html/--export-video show one agent; give one source")
    a, b, agent, labels = _comparison(args.source, args.episodes, args.seed)
    from her_lab.viewer import ReplayViewer

    viewer = ReplayViewer.compare(a, b, labels=labels, agent=agent, port=args.port, host=args.host).start()
    print(f"her_lab viewer: A = {labels[0]}, B = {labels[1]}, {a.n_episodes} episodes of {a.env_id} "
          "from the same starts and goals; Ctrl+C to stop", flush=True)
    viewer.serve_forever()
    return 0


def grid_overrides(env_id: str, extra: list[str]) -> dict:
    """The config changes that train flags after `her-lab sweep ... --` ask of every run of a grid:
    the HER flags (--strategy, --k, --cycles, --workers, --no-normalize, ...) and --set.
    UsageError for flags the grid sets itself (--seed, --epochs, ...) or that train does not take."""
    from her_lab.envs import check_env_id, is_goal_env_id
    from her_lab.experiment import ExperimentError, build_config, parse_assignments

    check_env_id(env_id)
    if not is_goal_env_id(env_id):
        return {}  # (the sweep refuses the env itself)
    said = io.StringIO()
    try:
        with contextlib.redirect_stderr(said):
            args = build_parser().parse_args(["train", env_id, *extra])
    except SystemExit:
        why = said.getvalue().strip().splitlines()[-1:] or [""]
        raise UsageError(f"-- {' '.join(extra)}: not `her-lab train` flags ({why[0].split('error: ')[-1]}; "
                         "see her-lab train --help)") from None
    given = [flag for flag, value in (("--preset", args.preset), ("--seed", args.seed != 0 or None),
                                      ("--run-dir", args.run_dir), ("--resume", args.resume or None),
                                      ("--epochs", args.epochs)) if value is not None]
    if given:
        raise UsageError(f"-- {' '.join(given)}: the sweep sets these itself (use --variants, --seeds and --epochs)")
    try:
        base = build_config(env_id)
        changes = _flag_changes(args, base)
        return {**changes, **parse_assignments(base.replace(**changes), args.set)}
    except (ExperimentError, ValueError) as err:
        raise UsageError(str(err)) from None


def cmd_sweep(args: argparse.Namespace) -> int:
    from her_lab.experiment import table
    from her_lab.sweep import resummarise, sweep

    if args.summarise_only:
        print(table(resummarise(args.env_id, args.out, args.eval_episodes)))
        return 0
    command = "her-lab " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["sweep"] else ""
    overrides = grid_overrides(args.env_id, args.extra) if args.extra else {}
    summary = sweep(args.env_id, args.variants, args.seeds, args.out, args.epochs, overrides, args.address,
                    args.cpus_per_run, args.eval_episodes, progress=not args.no_progress, command=command,
                    backend=args.backend)
    print(table(summary))
    print(f"summary: {args.out / 'summary.json'}, plot: {args.out / 'summary.png'}")
    for name, error in summary["failed"].items():
        print(f"her-lab sweep: run {name} failed: {error} (its train.log says more)", file=sys.stderr)
    return 1 if summary["failed"] else 0


def main(argv: Sequence[str] | None = None) -> int:
    from her_lab.envs import EnvError
    from her_lab.experiment import ExperimentError
    from her_lab.record import RecordingError
    from her_lab.runs import CheckpointError, RunDirError, TrainingInterrupted

    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if argv[:1] == ["sweep"] and "--" in argv:  # `her-lab sweep ... -- FLAGS`: train flags for every run
        extra, argv = argv[argv.index("--") + 1:], argv[:argv.index("--")]
    args = build_parser().parse_args(argv)
    args.extra = extra
    handlers = {"train": cmd_train, "eval": cmd_eval, "record": cmd_record, "view": cmd_view, "sweep": cmd_sweep}
    try:
        return handlers[args.command](args)
    except (UsageError, EnvError, CheckpointError, RunDirError, RecordingError, ExperimentError) as err:
        print(f"her-lab {args.command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except FloatingPointError as err:
        print(f"her-lab {args.command}: training diverged: {err}", file=sys.stderr)
        return 3
    except TrainingInterrupted as stop:
        print(f"her-lab {args.command}: {stop}", file=sys.stderr)
        return 130
    except KeyboardInterrupt as stop:
        print(f"her-lab {args.command}: {stop or 'interrupted; any checkpoint written before is intact'}",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
