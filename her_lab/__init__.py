"""her_lab: DDPG and Hindsight Experience Replay, small enough to read, fast enough to use.

The public surface, by step of the pseudocode (report Figures 1.1 and 1.2):

* environments   ``make_env``, ``make_vector_env``
* DDPG           ``DDPG``, ``critic_targets``, ``soft_update``, ``OrnsteinUhlenbeckNoise``, ``GaussianNoise``
* replay         ``ReplayBuffer``, ``EpisodeBuffer``
* hindsight      ``GoalStrategy``, ``sample_her_batch``, ``candidate_goals``, ``Normalizer``
* training       ``DDPGConfig``, ``HERConfig``; the loops are ``her_lab.train_ddpg.train_ddpg``
                 and ``her_lab.train_her.train_her``
* checkpoints    ``load_checkpoint``, ``evaluate_checkpoint``
* debugging      ``record_episodes``, ``record_pair``, ``Recording``, ``restore_state``; the 3D
                 viewer is ``her_lab.viewer.ReplayViewer`` (imported on demand: it probes the GL
                 backend), ``ReplayViewer.compare`` for two agents side by side, and the goals
                 each strategy gives a whole buffer are ``her_lab.goal_clouds``

One vocabulary for an episode of T steps, in the buffers, relabelling, recordings, goal clouds
and the viewer (gymnasium's dict keys ``observation``/``achieved_goal``/``desired_goal`` appear
only where an env's observation is read):

* ``obs`` s_0..s_T, ``ag`` the achieved goals ag_0..ag_T, ``g`` the desired goal: one per
  transition (T) in the buffers and collected episodes, one per state (T+1) in a ``Recording``,
  one per episode in ``goal_clouds.StoredEpisodes``; ``act`` a_0..a_{T-1} (the policy's; MuJoCo's
  actuator state is ``mj_act``), ``reward`` r_t = r(ag_{t+1}, g), ``success`` per step (a
  recording's info["is_success"]), ``q_value`` Q(s_t || g, a_t). As arrays these are data; an
  agent's ``act(obs, goal)`` and ``q_value(obs, goal)`` are the methods that compute them;
* a transition's ``next_obs`` and ``next_ag``, and ``goal``: the goal it is trained or acted
  with, g or a hindsight goal g';
* ``success_at_end``: an episode's success at its last step; ``success_rate``: its mean over
  test episodes (``her-lab eval``, final_eval.json); ``test_success``: the rate of the tests
  after an epoch (``test_successes`` of ``test_episodes``); ``final_success`` (the sweeps'
  summaries): each seed's final agent's ``success_rate`` on the test goals.
"""

import os as _os

_os.environ.setdefault("MUJOCO_GL", "egl")  # must be set before mujoco is imported

from her_lab._version import __version__  # noqa: E402
from her_lab.buffers import EpisodeBuffer, ReplayBuffer  # noqa: E402
from her_lab.config import DDPGConfig, HERConfig, ddpg_preset, her_preset  # noqa: E402
from her_lab.ddpg import DDPG, actor_loss, critic_loss, critic_targets, soft_update  # noqa: E402
from her_lab.envs import make_env, make_vector_env  # noqa: E402
from her_lab.evaluate import evaluate_checkpoint  # noqa: E402
from her_lab.her import GoalStrategy, candidate_goals, sample_her_batch  # noqa: E402
from her_lab.noise import GaussianNoise, NoiseKind, OrnsteinUhlenbeckNoise  # noqa: E402
from her_lab.normalizer import Normalizer  # noqa: E402
from her_lab.record import Recording, record_episodes, record_pair, restore_state  # noqa: E402
from her_lab.runs import load_checkpoint  # noqa: E402

__all__ = [
    "__version__", "DDPG", "DDPGConfig", "EpisodeBuffer", "GaussianNoise", "GoalStrategy", "HERConfig", "NoiseKind",
    "Normalizer", "OrnsteinUhlenbeckNoise", "ReplayBuffer", "actor_loss", "candidate_goals", "critic_loss",
    "critic_targets", "ddpg_preset", "evaluate_checkpoint", "her_preset", "load_checkpoint", "make_env",
    "make_vector_env", "sample_her_batch", "soft_update", "Recording", "record_episodes", "record_pair",
    "restore_state",
]
