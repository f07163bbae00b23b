"""Helpers for the course notebooks: exercise checks, source listings, shipped assets.

Every ``check_*`` function runs a learner's function and her_lab's on the same random
inputs and prints one line that starts with PASS or FAIL (with the first difference found
and, where it can tell, the likely mistake), or NOT ATTEMPTED YET while the exercise is
still the stub that raises NotImplementedError. It returns nothing, so a check cell shows
only that line. It catches the learner's exceptions and reports them as a FAIL, so a
notebook keeps running; tests pass ``raise_on_fail=True`` to turn a FAIL into an
AssertionError.

Grading (CI): with ``HER_LAB_SOLUTIONS=1`` in the environment, ``@course.exercise(name)``
replaces each learner's function by the reference answer in ``her_lab.course_solutions``
and every check raises unless it passes, so ``pytest --nbval-lax notebooks`` fails on any
check that the solutions do not pass.

Nothing here re-implements the algorithm: the reference answers are her_lab's own
functions (``soft_update``, ``critic_targets``, ``hindsight_goal_indices``,
``sample_her_batch``, ``Normalizer``, the env's ``compute_reward``).

The package: ``framework`` (exercises, reporting, listings, assets), the checks grouped by
notebook (``ddpg_checks``, ``her_checks``, ``loop_checks``, ``stats_checks``, ``maths_checks`` for
the exercises that start from the maths), concept questions (``quiz``, ``questions/``), the small
inputs they share (``fixtures``), and ``experiments`` (in-process runs over seeds for the
notebooks). ``from her_lab import course`` gives all of it as one namespace.
"""

from her_lab.course.ddpg_checks import check_clipped_targets, check_critic_targets, check_ddpg_update, check_soft_update
from her_lab.course.experiments import Runs, compare_with_predictions, last_test_success, plot_variants, run_variants
from her_lab.course.fixtures import _fetch_reward, _random_walk_buffer
from her_lab.course.framework import (
    PACKAGE_ROOT,
    SOLUTIONS_ENV,
    exercise,
    find_asset,
    grading,
    show_solution,
    show_source,
    show_table,
)
from her_lab.course.her_checks import (
    check_future_strategy,
    check_her_batch,
    check_relabel_batch,
    check_reward_function,
    check_strategy_sampler,
)
from her_lab.course.loop_checks import check_cycle, check_goal_tensors, check_normalize
from her_lab.course.maths_checks import (
    check_ou_stationary_std,
    check_relabelled_share,
    check_return_of_reaching,
    check_target_gap,
)
from her_lab.course.quiz import explain, quiz
from her_lab.course.stats_checks import check_predictions, check_summary, check_verdict

__all__ = [
    "PACKAGE_ROOT", "SOLUTIONS_ENV", "Runs", "check_clipped_targets", "check_critic_targets", "check_cycle",
    "check_ddpg_update", "check_future_strategy", "check_goal_tensors", "check_her_batch", "check_normalize",
    "check_predictions", "check_relabel_batch", "check_reward_function", "check_soft_update",
    "check_strategy_sampler", "check_summary", "check_verdict", "compare_with_predictions", "exercise",
    "last_test_success", "find_asset", "grading", "plot_variants", "run_variants", "show_solution", "show_source",
    "_fetch_reward", "_random_walk_buffer", "check_ou_stationary_std", "check_relabelled_share",
    "check_return_of_reaching", "check_target_gap", "explain", "quiz", "show_table",
]
