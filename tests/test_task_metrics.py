"""What an episode did with its object: travel, goals in the air."""

import numpy as np

from her_lab.buffers import EpisodeBuffer
from her_lab.task_metrics import LIFTED_METRES, MOVED_METRES, goal_travel, in_the_air


def test_goals_lifted_metres_above_the_rest_height_are_in_the_air():
    """Goals LIFTED_METRES or more above the rest height are "in the air"; with no object, none is."""
    ag = np.zeros((2, 5, 3), dtype=np.float32)
    ag[:] = [1.0, 0.8, 0.42]  # a block resting on the table...
    ag[0, :, 2] = 0.40  # ...one knocked below it (off the table's edge)...
    ag[1, 2:, 2] = 0.42 + 2 * LIFTED_METRES  # ...and one lifted from step 2 on
    assert in_the_air(ag, 0.42).any(axis=1).tolist() == [False, True]
    assert in_the_air(ag, 0.42)[1].tolist() == [False, False, True, True, True]
    edge = np.array([[1.0, 0.8, 0.42 + LIFTED_METRES * 0.9], [1.0, 0.8, 0.42 + LIFTED_METRES * 1.1]])
    assert in_the_air(edge, 0.42).tolist() == [False, True]
    assert in_the_air(np.full((3, 3), 9.0), None).tolist() == [False, False, False]


def test_travel_is_the_farthest_the_achieved_goal_got_from_its_start():
    ag = np.zeros((3, 5, 3), dtype=np.float32)
    ag[1, 2] = [0.0, 0.036, 0.048]  # 6 cm away at step 2, back at its start after
    ag[2, 1:] = [0.01, 0.0, 0.0]
    assert np.allclose(goal_travel(ag), [0.0, 0.06, 0.01])
    assert (goal_travel(ag) >= MOVED_METRES).tolist() == [False, True, False]


def test_the_buffer_keeps_each_stored_episodes_travel():
    buffer = EpisodeBuffer(2, 3, 1, horizon=4, capacity_transitions=40)
    episodes = {"obs": np.zeros((2, 5, 2), np.float32), "ag": np.zeros((2, 5, 3), np.float32),
                "g": np.zeros((2, 4, 3), np.float32), "act": np.zeros((2, 4, 1), np.float32)}
    episodes["ag"][1, 3:] = [0.0, 0.0, 0.07]
    slots = buffer.store(episodes)
    assert np.allclose(buffer.travel[slots], [0.0, 0.07])
