"""Run directories: config.json, metrics.csv, checkpoint.pt, learning_curve.png.

Checkpoints are written atomically (temp file, fsync, rename), so a run killed at any
moment leaves the previous checkpoint intact. Each carries a format version, the env id,
the shapes and the her_lab version; ``load_checkpoint`` checks them and says what is wrong.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import json
import os
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import torch

from her_lab._version import __version__

FORMAT_VERSION = 1
CHECKPOINT = "checkpoint.pt"
INTERRUPTED = "interrupted.pt"
RESUME_STATE = "resume_state-{epoch:04d}.pt"
"""Replay buffer and RNG states after an epoch; checkpoint.pt names the one that matches it."""
METRICS = "metrics.csv"
CONFIG = "config.json"
CURVE = "learning_curve.png"
RUN_FILES = (CHECKPOINT, INTERRUPTED, METRICS, CONFIG, CURVE)
RESUME_STATES = "resume_state*.pt"
"""Glob of the resume states in a run directory (and of the pre-0.2 resume_state.pt)."""


class CheckpointError(ValueError):
    """A missing, corrupt or mismatched checkpoint, with what to do about it."""


class RunDirError(ValueError):
    """A run directory that cannot be used as asked."""


_ctrl_c_pending = False


def install_ctrl_c_handler() -> None:
    """Ctrl+C (SIGINT) asks a training run to stop at the end of its current cycle (DDPG: step);
    a second Ctrl+C stops it at once.

    The first press only records the request, and the loops call ``raise_pending_ctrl_c``
    at those safe points. Raising from the handler itself could land anywhere: inside a
    weakref callback Python drops the exception ("Exception ignored in ...") and the run
    went on (seen in CI). A shell starts background jobs with SIGINT ignored, and a Ray worker
    starts its children with SIGINT blocked (the sweep's runs); this restores and unblocks it,
    so ``kill -INT`` stops such a run cleanly.
    """
    forget_pending_ctrl_c()
    signal.signal(signal.SIGINT, _on_ctrl_c)
    if hasattr(signal, "pthread_sigmask"):  # (POSIX)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _on_ctrl_c(signum: int, frame: Any) -> None:
    global _ctrl_c_pending
    if _ctrl_c_pending:
        raise KeyboardInterrupt  # the second Ctrl+C: now
    _ctrl_c_pending = True
    # (os.write: a print could re-enter a stream the signal interrupted)
    os.write(2, b"\nCtrl+C: stopping at the end of this cycle (press again to stop at once)\n")


def raise_pending_ctrl_c() -> None:
    """Raise the KeyboardInterrupt a first Ctrl+C asked for, at this safe point (and forget it)."""
    if _ctrl_c_pending:
        forget_pending_ctrl_c()
        raise KeyboardInterrupt


def forget_pending_ctrl_c() -> None:
    """The Ctrl+C was handled (its KeyboardInterrupt arrived): nothing is pending."""
    global _ctrl_c_pending
    _ctrl_c_pending = False


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl+C during training, raised after the agent of that moment was saved.

    ``saved`` is the ``interrupted.pt`` written (None without a run directory);
    ``next_step`` says how to go on (for HER: resume from the last completed epoch).
    """

    def __init__(self, saved: Path | None, next_step: str) -> None:
        super().__init__(saved, next_step)
        self.saved, self.next_step = saved, next_step

    def __str__(self) -> str:
        where = f"saved the agent as it was to {self.saved} (eval/record/view load it); " if self.saved else ""
        return f"interrupted: {where}{self.next_step}"


def prepare_run_dir(run_dir: Path, resume: bool, force: bool = False) -> bool:
    """Create ``run_dir``; refuse to mix a new run into an old one's files.

    Returns whether there is a checkpoint to resume from: ``--resume`` on a run that was
    stopped before its first checkpoint (only run files, no checkpoint.pt) starts it afresh.
    """
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise RunDirError(f"{run_dir} is a file, not a directory; choose another --run-dir")
    if resume:
        if (run_dir / CHECKPOINT).exists():
            _remove_partial_writes(run_dir)
            return True
        if not run_dir.is_dir() or not all(_is_run_file(f.name) for f in run_dir.iterdir()):
            raise RunDirError(f"--resume: no {CHECKPOINT} in {run_dir}; start without --resume")
        print(f"note: {run_dir} was stopped before its first checkpoint; starting it again from the beginning",
              file=sys.stderr)
        force = True
    if run_dir.exists() and any(run_dir.iterdir()) and not force:
        raise RunDirError(
            f"run directory {run_dir} is not empty; pass --resume to continue it, "
            "--force to overwrite it, or choose another --run-dir"
        )
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunDirError(f"cannot create run directory {run_dir} ({err.strerror}); choose another --run-dir") from None
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)
    for stale in run_dir.glob(RESUME_STATES):
        stale.unlink()
    _remove_partial_writes(run_dir)
    return False


def _remove_partial_writes(run_dir: Path) -> None:
    """Delete the PATH.tmp files a kill mid-write (``atomic_file``) left beside run files;
    PATH itself is the last complete version. Other ``.tmp`` files are not ours: kept."""
    for partial in run_dir.glob("*.tmp"):
        if _is_run_file(partial.name):
            partial.unlink()


def _is_run_file(name: str) -> bool:
    """A file a her_lab run writes (or is writing) in its run directory."""
    stem = name.removesuffix(".tmp")
    return stem in RUN_FILES or Path(stem).match(RESUME_STATES)


class DiskFullError(RunDirError):
    """No space left while writing a run file; the previous version of the file is intact."""


@contextlib.contextmanager
def atomic_file(path: Path, mode: str) -> Iterator[IO[Any]]:
    """Write to PATH.tmp, fsync, rename over PATH: readers see the old or the new file, never
    a partial one. On any failure the temporary file is removed and PATH left as it was."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, mode, **({} if "b" in mode else {"newline": ""})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT):
            raise DiskFullError(
                f"no space left on the disk while writing {path}; it was left as it was before, and so "
                "was every earlier checkpoint. Free some space (old runs/ directories) and continue with --resume"
            ) from err
        raise


def atomic_torch_save(obj: Any, path: Path) -> None:
    with atomic_file(path, "wb") as f:
        torch.save(obj, f)


def file_signature(path: Path) -> tuple[int, int, int] | None:
    """(inode, mtime in ns, size) of ``path``, None if it is absent: changes when the file is
    written or replaced (``atomic_file``'s rename always brings a new inode)."""
    try:
        st = Path(path).stat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def atomic_write_text(text: str, path: Path) -> None:
    with atomic_file(path, "w") as f:
        f.write(text)


def write_metrics(rows: list[dict[str, Any]], path: Path) -> None:
    """Rewrite metrics.csv from the rows (atomically: never a partial row)."""
    if not rows:
        return
    fields = list(rows[0].keys())
    for row in rows[1:]:
        fields += [k for k in row if k not in fields]
    with atomic_file(path, "w") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)


def read_metrics(path: Path) -> list[dict[str, float]]:
    with open(path, newline="") as f:
        return [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()}
                for row in csv.DictReader(f)]


def read_run_metrics(run_dir: Path) -> list[dict[str, float]]:
    """A run's metrics.csv rows, each with its test counts (``test_successes`` of
    ``test_episodes``): rows written before runs kept counts get them from their success rate
    and the run's ``test_episodes`` (config.json; without one they stay rates, which
    stats.steps_to_reach reads as fractions). RunDirError where a rate is no count of them."""
    run_dir = Path(run_dir)
    rows = read_metrics(run_dir / METRICS)
    missing = [r for r in rows if not r.get("test_successes", float("nan")) >= 0]
    if missing and (run_dir / CONFIG).exists():
        episodes = int(read_config(run_dir)["config"]["test_episodes"])
        for row in missing:
            count = round(row["test_success"] * episodes)
            if abs(count / episodes - row["test_success"]) > 1e-6:
                raise RunDirError(f"{run_dir / METRICS}: epoch {row['epoch']:.0f}'s test success "
                                  f"{row['test_success']} is not a count of {episodes} episodes")
            row["test_successes"], row["test_episodes"] = float(count), float(episodes)
    return rows


def write_config(meta: dict[str, Any], path: Path, resumed: bool = False) -> None:
    """Write config.json with the provenance of this start (her_lab.provenance): a fresh run
    records where it started; a resumed one keeps that and adds where it was resumed."""
    from her_lab import provenance

    here = provenance.collect()
    before = json.loads(path.read_text()) if resumed and path.exists() else {}
    if "provenance" in before:
        meta = {**meta, "provenance": before["provenance"], "resumed_on": [*before.get("resumed_on", []), here]}
    else:
        meta = {**meta, "provenance": here}
    atomic_write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n", path)


def read_config(path: Path) -> dict[str, Any]:
    """A run directory's config.json (``path`` the file or its run directory)."""
    path = Path(path)
    return json.loads((path / CONFIG if path.is_dir() else path).read_text())


# ---------------------------------------------------------------- what a run directory says
# The one place that reads a run directory's state: the sweep, the benchmarks, the viewer
# and the notebooks ask these rather than probing the files themselves.
FINAL_EVAL = "final_eval.json"
"""The final agent's score on fixed test goals (her_lab.experiment.evaluate_final writes it)."""


def is_run_dir(path: Path) -> bool:
    """Whether ``path`` is a folder that `her-lab train` wrote (config.json or checkpoint.pt)."""
    path = Path(path)
    return path.is_dir() and ((path / CONFIG).exists() or (path / CHECKPOINT).exists())


def run_env_id(run_dir: Path) -> str | None:
    """The env id a run trained on: from config.json, else from checkpoint.pt; None when the
    folder holds neither. CheckpointError for a corrupt checkpoint.pt without a config.json."""
    run_dir = Path(run_dir)
    try:
        return str(read_config(run_dir)["env_id"])
    except (OSError, ValueError, KeyError):
        pass
    if not (run_dir / CHECKPOINT).exists():
        return None
    return str(load_checkpoint(run_dir / CHECKPOINT)["env_id"])  # (CheckpointError if corrupt)


def epochs_planned(run_dir: Path) -> int | None:
    """The number of epochs the run was started for (config.json), None if unknown."""
    try:
        return int(read_config(run_dir)["config"]["epochs"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def epochs_done(run_dir: Path) -> int:
    """The epochs the run has completed: the rows of its metrics.csv (0 before the first)."""
    path = Path(run_dir) / METRICS
    return len(read_metrics(path)) if path.exists() else 0


def is_finished(run_dir: Path, epochs: int | None = None) -> bool:
    """A run is finished when it has completed ``epochs`` epochs (default: the number it was
    started for). The one definition the sweep, the benchmarks and the notebooks use."""
    wanted = epochs if epochs is not None else epochs_planned(run_dir)
    return wanted is not None and epochs_done(run_dir) >= wanted


def write_final_eval(run_dir: Path, result: dict[str, Any]) -> None:
    """Cache a final evaluation: ``result`` holds at least epoch, episodes and success_rate."""
    atomic_write_text(json.dumps(result) + "\n", Path(run_dir) / FINAL_EVAL)


def final_eval(run_dir: Path, episodes: int, epochs: int | None = None) -> dict[str, Any] | None:
    """The cached final evaluation of a finished run: the one of its last epoch (``epochs``,
    default the number it was started for) on ``episodes`` test episodes, else None (not
    evaluated yet, not finished, or scored on other episodes)."""
    path = Path(run_dir) / FINAL_EVAL
    if not path.exists():
        return None
    result = json.loads(path.read_text())
    wanted = epochs if epochs is not None else epochs_planned(run_dir)
    return result if result.get("epoch") == wanted and result.get("episodes") == episodes else None


def make_checkpoint(*, algo: str, env_id: str, config: dict[str, Any], shapes: dict[str, int],
                    agent_state: dict[str, Any], progress: dict[str, Any],
                    metrics: list[dict[str, Any]], seed: int, command: str) -> dict[str, Any]:
    return {
        "format_version": FORMAT_VERSION, "her_lab_version": __version__, "algo": algo,
        "env_id": env_id, "config": config, "shapes": shapes, "agent": agent_state,
        "progress": progress, "metrics": metrics, "seed": seed, "command": command,
    }


REQUIRED_KEYS = ("format_version", "algo", "env_id", "config", "shapes", "agent", "progress", "metrics")


def load_checkpoint(path: Path, env_id: str | None = None) -> dict[str, Any]:
    """Load and validate a checkpoint; raise CheckpointError saying what is wrong."""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} does not exist; train one with `her-lab train`")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - bytes that are no pickle fail in any of a dozen ways (KeyError, IndexError, ...)
        raise CheckpointError(
            f"checkpoint {path} is corrupt or truncated ({type(err).__name__}); "
            "use an earlier copy or train again"
        ) from err
    if not isinstance(ckpt, dict) or any(k not in ckpt for k in REQUIRED_KEYS):
        raise CheckpointError(f"{path} is not a her_lab checkpoint (missing keys)")
    if ckpt["format_version"] != FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint format {ckpt['format_version']}, this her_lab reads "
            f"{FORMAT_VERSION}; use the her_lab version that wrote it ({ckpt.get('her_lab_version')})"
        )
    if env_id is not None and ckpt["env_id"] != env_id:
        raise CheckpointError(f"{path} was trained on {ckpt['env_id']}, not {env_id}")
    return ckpt


RESUME_STATE_KEYS = ("epoch", "buffer", "rng")


def _numpy_safe_globals() -> list[Any]:
    """The numpy names a resume state's pickled arrays need (and nothing that runs code)."""
    import numpy as np

    dtypes = [type(np.dtype(name)) for name in ("float32", "float64", "int64", "int32", "uint8", "bool")]
    core = getattr(np, "_core", None) or np.core  # (numpy 1.26 calls it np.core)
    return [core.multiarray._reconstruct, np.ndarray, np.dtype, *dtypes]


def load_resume_state(path: Path) -> dict[str, Any]:
    """Load a ``resume_state-NNNN.pt`` (replay buffer and RNG states after an epoch) with
    ``weights_only=True`` (numpy arrays allowed); raise CheckpointError saying what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"resume state {path} does not exist; a HER run with a run directory writes "
                              f"one after each epoch ({RESUME_STATE.format(epoch=1)}, ...)")
    try:
        with torch.serialization.safe_globals(_numpy_safe_globals()):
            state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - as load_checkpoint: junk fails in many ways
        raise CheckpointError(f"{path} is not a her_lab resume state, or it is corrupt or truncated "
                              f"({type(err).__name__}); a run writes them as {RESUME_STATES}") from err
    if isinstance(state, dict) and all(k in state for k in REQUIRED_KEYS):
        raise CheckpointError(f"{path} is a her_lab checkpoint (the agent), not a resume state; the run's "
                              f"replay buffer is in the {RESUME_STATES} beside it")
    if not isinstance(state, dict) or any(k not in state for k in RESUME_STATE_KEYS) \
            or not isinstance(state["buffer"], dict) or any(k not in state["buffer"] for k in ("ag", "g")):
        raise CheckpointError(f"{path} is not a her_lab resume state (it needs the keys {list(RESUME_STATE_KEYS)}, "
                              "a buffer with 'ag' and 'g')")
    return state
