"""The replay viewer: server-side scene state, ports, GL fallback, exports, browser."""

from __future__ import annotations

import os
import socket
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from her_lab.goal_clouds import StoredEpisodes
from her_lab.her import RELABELLING_STRATEGIES as STRATEGIES
from her_lab.her import candidate_goals
from her_lab.record import Recording, RecordingError, record_episodes
from her_lab.viewer import ReplayViewer, export_html, export_video, render_frames
from her_lab.viewer.analysis import HindsightMarkers
from her_lab.viewer.browser import CHROMIUM, CHROMIUM_ARGS
from her_lab.viewer.camera import choose_gl_backend, probe_gl_backend, select_gl_backend
from her_lab.viewer.layout import disc_box, label_size, layout_labels, orbit, robot_view, task_points
from her_lab.viewer.plot import CURSOR_RGB, EpisodePlot
from her_lab.viewer.scene import label_groups, reward_colors, use_model_colours
from tests.helpers import wait_for


@pytest.fixture(scope="module")
def rec() -> Recording:
    return record_episodes("random", "FetchPush-v4", episodes=2, seed=0)


@pytest.fixture(scope="module")
def viewer(rec: Recording):
    v = ReplayViewer(rec, port=0).start()
    yield v
    v.close()


class ZeroAgent:
    """Does nothing; Q = -|object - g| (enough to drive the Q landscape and what-if)."""

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), 4), dtype=np.float32)

    def q_value(self, obs: np.ndarray, goal: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        return -np.linalg.norm(obs[:, 3:6] - goal, axis=1)


def body_position(viewer: ReplayViewer, body: str, scene=None) -> np.ndarray:
    """Where mjviser's batched handle draws ``body`` (server-side state), in its scene's frame."""
    scene = scene or viewer.scene
    model = scene.env.unwrapped.model
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    for group in scene.mj._mesh_groups:
        hits = np.flatnonzero(group.body_ids == body_id)
        if hits.size:
            return np.asarray(group.handle.batched_positions)[hits[0]]
    raise KeyError(body)


@pytest.mark.parametrize("step", [0, 17, 50])
def test_set_step_moves_the_scene_to_the_recorded_positions(viewer: ReplayViewer, rec: Recording, step: int) -> None:
    viewer.set_episode(1)
    viewer.set_step(step)
    assert (viewer.episode, viewer.step) == (1, step)
    np.testing.assert_allclose(body_position(viewer, "object0"), rec.ag[1, step], atol=1e-5)
    np.testing.assert_allclose(viewer.scene.goal.position, rec.g[1, step], atol=1e-6)
    np.testing.assert_allclose(viewer.scene.achieved.position, rec.ag[1, step], atol=1e-6)
    assert viewer._gui["step"].value == step
    trail = np.asarray(viewer.scene.grip_trail.points)
    np.testing.assert_allclose(trail[:, 0], rec.grip_pos[1, :-1], atol=1e-5)


def test_set_step_clips_and_episode_switch_resets(viewer: ReplayViewer, rec: Recording) -> None:
    viewer.set_step(999)
    assert viewer.step == rec.horizon
    viewer.set_episode(0)
    assert (viewer.episode, viewer.step) == (0, 0)
    with pytest.raises(IndexError):
        viewer.set_episode(5)


def test_markers_in_the_scene_are_the_candidate_goals(viewer: ReplayViewer, rec: Recording) -> None:
    viewer.set_episode(1)
    viewer.configure_hindsight(k=5, labels=True)
    viewer.set_step(12)
    assert viewer._gui["k"].value == 5
    for strategy in ("final", "future", "episode", "random"):
        goals, _ = candidate_goals(rec.ag[1], 12, strategy, 5, viewer.marker_rng(strategy),
                                   other_episodes=rec.ag)
        np.testing.assert_allclose(viewer.scene.marker_positions(strategy), goals, atol=1e-6)
    viewer.configure_hindsight({"final", "future", "episode"})
    assert viewer.scene.marker_positions("random") is None and not viewer._gui["strategy_random"].value
    assert viewer.k == 5 and viewer._gui["strategy_final"].value
    viewer.set_step(rec.horizon)  # the final state starts no transition: no markers
    assert viewer.scene.marker_positions("future") is None
    viewer.configure_hindsight({"final", "future", "episode", "random"})
    with pytest.raises(ValueError, match="unknown strategies"):
        viewer.configure_hindsight({"fancy"})


def test_the_first_view_frames_the_task(viewer: ReplayViewer, rec: Recording) -> None:
    """Every goal, the block and the gripper project into the middle of a 1000 x 700
    canvas at the first view; the whole-robot view is farther away."""
    pose = viewer.scene.view
    px, depth = pose.project(task_points(rec), 1000, 700)
    assert (depth > 0).all()
    assert (np.abs(px[:, 0] - 500) < 0.35 * 1000).all() and (np.abs(px[:, 1] - 350) < 0.35 * 700).all(), px
    goal_px, _ = pose.project(rec.g[:, 0], 1000, 700)
    assert (np.abs(goal_px - [500, 350]) < [300, 210]).all(), "a goal is outside the central 60% of the view"
    np.testing.assert_allclose(viewer.server.initial_camera.position, pose.position)
    assert np.linalg.norm(robot_view().position - robot_view().look_at) > np.linalg.norm(pose.position - pose.look_at)
    viewer.set_view("robot")
    np.testing.assert_allclose(viewer.server.initial_camera.position, robot_view().position)
    viewer.set_view("task")
    np.testing.assert_allclose(viewer.server.initial_camera.look_at, pose.look_at)
    with pytest.raises(ValueError, match="unknown view"):
        viewer.set_view("top")


def test_projection_puts_the_look_at_point_in_the_centre() -> None:
    pose = orbit(np.array([1.3, 0.75, 0.5]), 1.0, 150.0, -30.0)
    px, depth = pose.project(np.array([[1.3, 0.75, 0.5], [1.3, 0.75, 0.6]]), 800, 600)
    np.testing.assert_allclose(px[0], [400, 300], atol=1e-9)
    assert depth[0] == pytest.approx(1.0) and px[1, 1] < 300  # higher in the world is higher on screen
    forward, right, up = pose.axes()
    assert abs(forward @ right) < 1e-12 and abs(forward @ up) < 1e-12 and up[2] > 0


def _apart(boxes: np.ndarray) -> bool:
    return all(not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3])
               for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_label_layout_keeps_boxes_apart_on_any_taller_canvas() -> None:
    """Clustered goals (the block that barely moved): laid out at 480 px, the labels'
    boxes overlap neither each other nor the goal's, at 480 px and at 700 px."""
    rng = np.random.default_rng(0)
    pose = orbit(np.array([1.3, 0.75, 0.45]), 1.0, 150.0, -32.0)
    points = np.array([1.3, 0.75, 0.42]) + rng.normal(scale=0.01, size=(8, 3))
    texts = [f"j={j} r=-1" for j in rng.integers(0, 50, 8)]
    goal = disc_box(points[0], 0.05, pose)
    layout = layout_labels(points, texts, pose, avoid=goal[None])
    assert _apart(np.concatenate([layout.boxes, goal[None]])) and layout.lifted.any()
    for height in (480, 700, 1000):
        px, _ = pose.project(layout.positions, height * 1.5, height)
        sizes = np.array([label_size(t) for t in texts])
        boxes = np.concatenate([px - [0, 1] * sizes[:, [1]], px + [1, 0] * sizes[:, [0]]], axis=1)
        assert _apart(boxes), height
    assert len(layout_labels(np.zeros((0, 3)), [], pose).positions) == 0


def test_label_groups_merge_goals_in_one_place() -> None:
    goals = np.array([[1.0, 0.5, 0.4], [1.0, 0.5, 0.4], [1.004, 0.5, 0.4], [1.2, 0.5, 0.4], [1.0, 0.5, 0.4]])
    m = HindsightMarkers("future", goals, np.array([30, 41, 38, 12, 20]), np.array([-1.0, -1.0, -1.0, -1.0, 0.0]))
    texts = [t for t, _ in label_groups(m)]
    assert texts == ["j=30,38,41 r=-1", "j=12 r=-1", "j=20 r=0"]


def test_only_the_chosen_strategy_is_labelled_and_all_goals_are_listed(viewer: ReplayViewer) -> None:
    viewer.set_episode(1)
    viewer.configure_hindsight({"final", "future", "episode", "random"}, k=4, labels=True, label_strategy="episode")
    viewer.set_step(12)
    assert viewer._gui["labels"].value == "episode"
    episode = next(m for m in viewer.markers if m.strategy == "episode")
    assert viewer.scene.label_texts == [t for t, _ in label_groups(episode)]
    assert len(viewer.scene.label_handles) == len(viewer.scene.label_texts)
    table = viewer._gui["goals_text"].content
    assert table.count("| random |") == table.count("| future |") == 4
    for m in viewer.markers:
        for j in m.source_steps:
            assert f"| {m.strategy} | {j} |" in table
    viewer.configure_hindsight(labels=False)
    assert viewer._gui["labels"].value == "off" and viewer.scene.label_handles == []
    viewer.configure_hindsight(labels=True, label_strategy="future")
    with pytest.raises(ValueError, match="unknown label strategy"):
        viewer.configure_hindsight(label_strategy="fancy")


def test_the_scene_has_the_models_colours() -> None:
    """mjviser takes a material's rgba over the geom's; the scene's model gives each geom
    MuJoCo's own colour: the blue arm links stay blue, the table and block take their
    materials' grey."""
    from mjviser.conversions import create_primitive_mesh

    from her_lab.envs import make_env

    env = make_env("FetchPickAndPlace-v4")
    model = env.unwrapped.model
    before = {name: (model.geom(name).rgba.copy(), model.mat_rgba[model.geom(name).matid[0]].copy())
              for name in ("robot0:shoulder_lift_link", "object0")}
    use_model_colours(model)
    np.testing.assert_allclose(model.geom("robot0:shoulder_lift_link").rgba, before["robot0:shoulder_lift_link"][0])
    np.testing.assert_allclose(model.geom("object0").rgba, before["object0"][1])  # default rgba: the material's
    assert (model.geom_matid == -1).all()
    block = create_primitive_mesh(model, model.geom("object0").id)
    np.testing.assert_array_equal(block.visual.vertex_colors[0, :3], (before["object0"][1][:3] * 255).astype(np.uint8))
    env.close()


def test_controls_need_a_started_viewer(rec: Recording) -> None:
    with pytest.raises(RuntimeError, match="start"):
        ReplayViewer(rec, port=0).set_step(3)


def test_reward_colors() -> None:
    np.testing.assert_array_equal(reward_colors(np.array([0.0, -1.0])), [[40, 200, 60], [220, 40, 40]])


def test_panel_plot_has_a_cursor(rec: Recording) -> None:
    plot = EpisodePlot(rec.q_value[0], rec.distance_to_goal(0), rec.reward[0], rec.distance_threshold)
    frame = plot.frame(20)
    assert frame.ndim == 3 and frame.shape[2] == 3
    assert (frame[:, plot.cursor_x[20]] == CURSOR_RGB).all()
    assert plot.cursor_x[0] < plot.cursor_x[20] < plot.cursor_x[50]


def test_playback_advances(viewer: ReplayViewer) -> None:
    viewer.set_step(0)
    viewer.speed = 4.0
    viewer.play()
    time.sleep(0.6)
    viewer.pause()
    viewer.speed = 1.0
    assert viewer.step > 3


def test_camera_image_and_timings(viewer: ReplayViewer) -> None:
    assert viewer.timings["scene_build_s"] > 0 and viewer.timings["step_update_s"] > 0
    if not viewer.camera_available:
        pytest.skip(viewer.camera_status)
    img = viewer.render_camera(0, 10)
    assert img.shape == (480, 480, 3) and img.std() > 5
    assert "camera" in viewer._gui


def test_buffer_goals_control_adds_and_removes_scene_nodes(viewer: ReplayViewer, rec: Recording) -> None:
    scene = viewer.server.scene
    viewer.show_buffer_goals(True, max_points=30)
    names = [f"/overlays/buffer/{s}" for s in ("final", "future", "episode", "random", "desired")]
    assert viewer.scene.buffer_node_names == names and all(scene.get_handle_by_name(n) for n in names)
    for strategy, cloud in viewer.buffer_clouds.items():
        drawn = np.asarray(scene.get_handle_by_name(f"/overlays/buffer/{strategy}").points)
        assert len(drawn) == 30 and all((np.abs(cloud.goals - p).max(1) < 1e-6).any() for p in drawn)
    np.testing.assert_allclose(scene.get_handle_by_name(names[-1]).points, rec.g[:, 0], atol=1e-6)
    assert "| future |" in viewer._gui["buffer_text"].content and viewer._gui["buffer_on"].value
    viewer.show_buffer_goals(True, {"final"})
    assert viewer.scene.buffer_node_names == [names[0], names[-1]] and scene.get_handle_by_name(names[1]) is None
    assert viewer._gui["buffer_strategy"].value == "final"
    viewer.show_buffer_goals(False, set(STRATEGIES))
    assert viewer.scene.buffer_node_names == [] and not any(scene.get_handle_by_name(n) for n in names)
    with pytest.raises(ValueError, match="unknown strategies"):
        viewer.show_buffer_goals(True, {"fancy"})


def test_a_buffer_of_another_env_is_refused(rec: Recording) -> None:
    other = StoredEpisodes("FetchReach-v4", rec.ag, rec.g[:, 0], "reach")
    with pytest.raises(RecordingError, match="the buffer is of FetchReach-v4"):
        ReplayViewer(rec, buffer=other)


def test_q_landscape_needs_an_agent(viewer: ReplayViewer) -> None:
    with pytest.raises(RuntimeError, match="needs an agent"):
        viewer.show_q_landscape(True)
    with pytest.raises(RuntimeError, match="needs an agent"):
        viewer.run_what_if(np.zeros(3))


def test_busy_port_takes_the_next_free_one(rec: Recording, capsys) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        v = ReplayViewer(rec, port=port, camera=False).start()
        try:
            assert v.port != port
            assert f"port {port} is busy" in capsys.readouterr().out
        finally:
            v.close()


def test_without_gl_and_with_an_agent(rec: Recording, monkeypatch) -> None:
    def no_gl(*args, **kwargs):
        raise RuntimeError("no EGL display")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    v = ReplayViewer(rec, agent=ZeroAgent(), port=0).start()
    try:
        assert not v.camera_available and "camera images off" in v.camera_status
        assert "camera_text" in v._gui and v.render_camera() is None
        v.set_step(5)
        v.show_q_landscape(True)
        assert v._gui["q_on"].value
        assert v.scene.q_cloud.visible and np.asarray(v.scene.q_cloud.points).shape[1] == 3
        goal = rec.g[0, 0] + np.array([0.05, 0.0, 0.0])
        result = v.run_what_if(goal)
        assert result.grip_pos.shape == (rec.horizon - 5 + 1, 3)
        assert v.scene.what_if_goal.visible and v.scene.what_if_grip.visible
        np.testing.assert_allclose(v.scene.what_if_goal.position, goal)
    finally:
        v.close()


def test_gl_backend_choice() -> None:
    assert choose_gl_backend(lambda b: b == "osmesa") == "osmesa"
    assert choose_gl_backend(lambda b: True) == "egl"
    assert choose_gl_backend(lambda b: False) is None
    assert select_gl_backend(lambda b: False, mujoco_loaded=True) == os.environ["MUJOCO_GL"]  # fixed once loaded


def test_probe_agrees_with_the_in_process_camera(viewer: ReplayViewer) -> None:
    assert probe_gl_backend(os.environ["MUJOCO_GL"]) == viewer.camera_available


def test_select_gl_backend_falls_back_to_osmesa_then_none(monkeypatch, capsys) -> None:
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.delenv("HER_LAB_GL_CHECKED", raising=False)
    assert select_gl_backend(lambda b: b == "osmesa", mujoco_loaded=False) == "osmesa"
    assert os.environ["MUJOCO_GL"] == "osmesa" and "egl is unavailable" in capsys.readouterr().out
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.delenv("HER_LAB_GL_CHECKED")
    assert select_gl_backend(lambda b: False, mujoco_loaded=False) is None
    assert os.environ["MUJOCO_GL"] == "disable" and "without camera images" in capsys.readouterr().out
    monkeypatch.setenv("MUJOCO_GL", "glfw")  # any other explicit choice is left alone
    monkeypatch.delenv("HER_LAB_GL_CHECKED")
    assert select_gl_backend(lambda b: False, mujoco_loaded=False) == "glfw"


def test_export_html_is_self_contained_and_small(rec: Recording, tmp_path) -> None:
    path = export_html(rec, tmp_path / "replay.html", episode=1)
    text = path.read_text()
    assert "__VISER_EMBED_DATA__" in text and path.stat().st_size < 3_000_000


@pytest.mark.slow  # renders the episode's 51 frames offscreen, twice
def test_export_video(rec: Recording, tmp_path) -> None:
    import imageio.v3 as iio

    try:
        frames = render_frames(rec, 0, size=96)
    except RuntimeError as err:
        pytest.skip(str(err))
    assert frames.shape == (rec.horizon + 1, 96, 96, 3)
    gif = export_video(rec, tmp_path / "replay.gif", size=96)
    assert iio.improps(gif).shape[0] == rec.horizon + 1
    with pytest.raises(ValueError, match=".gif or .mp4"):
        export_video(rec, tmp_path / "replay.avi")
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
            export_video(rec, tmp_path / "replay.mp4", size=96)
    else:
        assert export_video(rec, tmp_path / "replay.mp4", size=96).stat().st_size > 0


# ------------------------------------------------------------------------------ two agents
class PushAgent(ZeroAgent):
    """Moves the gripper along +x; Q = -2 |object - g| (another curve than ZeroAgent's)."""

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return np.tile(np.array([1.0, 0.0, 0.0, 0.0], np.float32), (len(obs), 1))

    def q_value(self, obs: np.ndarray, goal: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        return 2.0 * super().q_value(obs, goal, act)


@pytest.fixture(scope="module")
def pair() -> tuple[Recording, Recording]:
    from her_lab.record import record_pair

    return record_pair(ZeroAgent(), PushAgent(), "FetchPush-v4", episodes=2, seed=0)


@pytest.fixture(scope="module")
def compare_viewer(pair):
    v = ReplayViewer.compare(*pair, labels=("zero.pt", "push.pt"), port=0, camera=False).start()
    yield v
    v.close()


def test_comparison_plot_has_both_agents_curves(pair) -> None:
    from her_lab.viewer.plot import AGENT_COLORS, ComparisonPlot, Curves

    a, b = pair
    plot = ComparisonPlot([Curves.of(a, 1, "A: zero"), Curves.of(b, 1, "B: push")], a.distance_threshold)
    assert set(plot.drawn) == {("Q", "A: zero"), ("Q", "B: push"), ("distance", "A: zero"), ("distance", "B: push")}
    np.testing.assert_allclose(plot.drawn["Q", "A: zero"], a.q_value[1], rtol=1e-6)
    np.testing.assert_allclose(plot.drawn["Q", "B: push"], b.q_value[1], rtol=1e-6)
    np.testing.assert_allclose(plot.drawn["distance", "B: push"], b.distance_to_goal(1))
    assert not np.allclose(a.q_value[1], b.q_value[1])
    from matplotlib.colors import to_rgb

    for color in AGENT_COLORS:  # both curves are on the pixels
        rgb = np.array(to_rgb(color)) * 255
        assert (np.abs(plot.image.astype(float) - rgb).max(axis=-1) < 30).sum() > 50, color
    frame = plot.frame(20)
    assert (frame[:, plot.cursor_x[20]] == CURSOR_RGB).all() and plot.cursor_x[0] < plot.cursor_x[20] < plot.cursor_x[50]


def test_compare_viewer_replays_both_agents_side_by_side(compare_viewer: ReplayViewer, pair) -> None:
    from her_lab.viewer.compare import B_OFFSET, B_ROOT
    from her_lab.viewer.plot import ComparisonPlot

    a, b = pair
    v = compare_viewer
    v.set_episode(1)
    v.set_step(30)
    np.testing.assert_allclose(body_position(v, "object0"), a.ag[1, 30], atol=1e-5)
    np.testing.assert_allclose(body_position(v, "object0", v.scene_b), b.ag[1, 30], atol=1e-5)
    np.testing.assert_allclose(body_position(v, "robot0:r_gripper_finger_link", v.scene_b),
                               b.grip_pos[1, 30], atol=0.03)
    np.testing.assert_allclose(v.scene_b.goal.position, b.g[1, 30])
    # Two scenes of one model, no node names shared: B's all lie under its root, placed beside A.
    names_a = {g.handle.name for g in v.scene.mj._mesh_groups}
    names_b = {g.handle.name for g in v.scene_b.mj._mesh_groups}
    assert len(names_a) == len(names_b) > 10 and not names_a & names_b
    assert all(n.startswith(B_ROOT + "/") for n in names_b) and not any(n.startswith(B_ROOT) for n in names_a)
    # Titled in 3D and in the panel, with each agent's success on the episode.
    assert (v.scene.title.text, v.scene_b.title.text) == ("A: zero.pt", "B: push.pt")
    agents = v._gui["agents"].content
    assert "| **A** | zero.pt |" in agents and "| **B** | push.pt |" in agents
    for rec, side in ((a, "A"), (b, "B")):
        outcome = "success" if rec.success_at_end[1] else "failure"
        assert f"| **{side}** | {'zero.pt' if side == 'A' else 'push.pt'} | {outcome} |" in agents
    assert v.episode_labels[1].startswith("1: A ") and " · B " in v.episode_labels[1]
    assert f"|ag-g| = {b.distance_to_goal(1)[30]:.3f}" in v._gui["info"].content
    assert isinstance(v.plot(1), ComparisonPlot) and {label for _, label in v.plot(1).drawn} == {"A: zero.pt", "B: push.pt"}
    # The first view holds both tasks; B stands to the right of A.
    from her_lab.viewer.layout import task_points

    px_a, _ = v.scene.view.project(task_points(a), 1000, 700)
    px_b, _ = v.scene.view.project(task_points(b) + B_OFFSET, 1000, 700)
    for px in (px_a, px_b):
        assert ((px > 0) & (px < [1000, 700])).all()
    assert px_b[:, 0].min() > px_a[:, 0].max()
    with pytest.raises(RecordingError, match="keeps its two recordings"):
        v.reload_recording(a)


def test_compare_needs_the_same_episodes(rec: Recording, pair) -> None:
    with pytest.raises(RecordingError, match="different start state"):
        ReplayViewer.compare(pair[0], record_episodes("zero", "FetchPush-v4", episodes=2, seed=9))
    with pytest.raises(RecordingError, match="FetchPush-v4 and B of FetchReach-v4"):
        ReplayViewer.compare(rec, record_episodes("zero", "FetchReach-v4", episodes=2, seed=0))


def test_export_html_of_a_comparison(pair, tmp_path) -> None:
    path = export_html(pair[0], tmp_path / "compare.html", episode=1, compare=pair[1], labels=("zero.pt", "push.pt"))
    text = path.read_text()
    assert "__VISER_EMBED_DATA__" in text and path.stat().st_size < 3_000_000


def _embedded_messages(html: str) -> list[dict]:
    """The scene messages an exported page plays back (viser's embedded recording:
    base64 of [8-byte size][zstd of [8-byte msgpack length][msgpack]...])."""
    import base64
    import re

    import msgspec
    import zstandard

    data = base64.b64decode(re.search(r'__VISER_EMBED_DATA__="([^"]+)"', html).group(1))
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=int.from_bytes(data[:8], "little"))
    n = int.from_bytes(inner[:8], "little")
    return [message for _, message in msgspec.msgpack.decode(inner[8:8 + n])["messages"]]


def test_export_carries_no_environment_map_and_draws_its_canvas_at_once(rec: Recording, tmp_path) -> None:
    """viser's player resets the environment at every loop, and a map in the file would
    restart its image's load each time: under software WebGL no load completes and the
    canvas stays at opacity 0.05 (export._leave_out_environment_map)."""
    html = export_html(rec, tmp_path / "replay.html").read_text()
    types = {m["type"] for m in _embedded_messages(html)}
    assert "EnvironmentMapMessage" not in types and {"BatchedMeshesMessage", "IcosphereMessage"} <= types
    assert html.index("opacity: 1 !important") < html.index("</head>")


# ------------------------------------------------------------------------------ browser
# Each test looks at the 3D scene a browser draws: a change made on the server (a step,
# a node shown or hidden) must change the pixels where the camera says it should.
SMALL = {"width": 1200, "height": 640}  # wide enough that the panel leaves the middle free
PANEL_PX = 360  # the live viewer's panel floats over the right of the canvas


def _open_settled(browser, url: str):
    """A page on ``url`` at SMALL and one canvas resolution, drawn, notifications gone:
    (page, canvas box, its first settled frame)."""
    from her_lab.viewer.browser import (
        canvas_box,
        dismiss_notifications,
        wait_for_environment_light,
        wait_until_steady,
        with_fixed_dpr,
    )

    page = browser.new_page(viewport=SMALL)
    page.goto(with_fixed_dpr(url))
    box = canvas_box(page)
    wait_for_environment_light(page)
    wait_until_steady(page, box)
    dismiss_notifications(page)
    return page, box, wait_until_steady(page, box)


class _FramesPage:
    """A stand-in for a playwright page whose screenshots are the given frames, in turn."""

    def __init__(self, *frames: np.ndarray) -> None:
        self.frames, self.shots = frames, 0

    def screenshot(self, **_) -> bytes:
        import imageio.v3 as iio

        self.shots += 1
        return iio.imwrite("<bytes>", self.frames[(self.shots - 1) % len(self.frames)], extension=".png")


def test_wait_until_steady_returns_a_settled_frame_or_says_it_never_settled() -> None:
    from her_lab.viewer.browser import NotSteady, wait_until_steady

    scene = np.zeros((8, 8, 3), np.uint8)
    scene[:, 4:] = 200
    moved = np.roll(scene, 1, axis=1)
    page = _FramesPage(moved, scene, scene)
    np.testing.assert_array_equal(wait_until_steady(page, poll=0), scene)
    assert page.shots == 3  # the first frame that agrees with the one before it
    with pytest.raises(NotSteady, match="still changing"):
        wait_until_steady(_FramesPage(scene, moved), timeout=0.05, poll=0.01)
    with pytest.raises(NotSteady, match="blank"):
        wait_until_steady(_FramesPage(np.zeros_like(scene)), timeout=0.05, poll=0.01)


def test_with_fixed_dpr_sets_one_pixel_ratio_in_any_url() -> None:
    from her_lab.viewer.browser import with_fixed_dpr

    assert with_fixed_dpr("http://127.0.0.1:8080") == "http://127.0.0.1:8080?fixedDpr=1"
    assert with_fixed_dpr("file:///tmp/replay.html") == "file:///tmp/replay.html?fixedDpr=1"
    assert with_fixed_dpr("http://localhost:8080/?a=1#x") == "http://localhost:8080/?a=1&fixedDpr=1#x"
    assert with_fixed_dpr("http://localhost:8080/#x") == "http://localhost:8080/?fixedDpr=1#x"
    assert with_fixed_dpr("http://localhost:8080/?fixedDpr=0.5&a=") == "http://localhost:8080/?a=&fixedDpr=1"


def _need_chromium() -> None:
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is missing (apt-get install -y chromium)")


def _changed(a: np.ndarray, b: np.ndarray, level: int = 40) -> np.ndarray:
    """Pixels (H, W) bool where two screenshots differ by more than ``level``."""
    return np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=-1) > level


def _region(pose, points: np.ndarray, size: dict[str, int], radius_px: float) -> np.ndarray:
    """A mask (H, W) of the screen discs of ``radius_px`` around world points (N, 3)."""
    px, _ = pose.project(points, size["width"], size["height"])
    yy, xx = np.mgrid[0:size["height"], 0:size["width"]]
    return np.any([(xx - x) ** 2 + (yy - y) ** 2 < radius_px ** 2 for x, y in px], axis=0)


def _client_pose(v: ReplayViewer):
    """The camera the browser reports (viser's client.camera), as a CameraPose."""
    from her_lab.viewer.layout import CameraPose

    cam = next(iter(v.server.get_clients().values())).camera
    return CameraPose(np.asarray(cam.position, float), np.asarray(cam.look_at, float), float(cam.fov))


def block_moves_once(rec: Recording, e: int = 0, s: int = 20, shift: float = 0.07, steps: int = 1) -> Recording:
    """Episode e frozen at step s, except steps s+1 .. s+steps where only the block is
    ``shift`` m further along x (restored from the named state arrays, not sim_state)."""
    import dataclasses

    from her_lab.envs import make_env

    fields = {}
    for name in ("qpos", "qvel", "mj_act", "mocap_pos", "mocap_quat", "time", "obs", "ag", "g", "grip_pos"):
        a = getattr(rec, name)[e:e + 1].copy()
        a[:] = a[:, s:s + 1]
        fields[name] = a
    fields["qvel"][:] = 0.0
    env = make_env(rec.env_id)
    adr = env.unwrapped.model.joint("object0:joint").qposadr[0]
    env.close()
    fields["qpos"][0, s + 1:s + 1 + steps, adr] += shift
    fields["ag"][0, s + 1:s + 1 + steps, 0] += shift
    fields["sim_state"] = np.zeros((1, rec.horizon + 1, 1))
    for name in ("act", "reward", "success", "q_value"):
        fields[name] = getattr(rec, name)[e:e + 1]
    return dataclasses.replace(rec, **fields)


def _where(mask: np.ndarray) -> str:
    """Where the True pixels of ``mask`` lie, for an assertion message."""
    ys, xs = np.nonzero(mask)
    if not len(xs):
        return "none"
    return (f"{len(xs)} px, x {xs.min()}-{xs.max()}, y {ys.min()}-{ys.max()}, "
            f"centre ({xs.mean():.0f}, {ys.mean():.0f})")


def _view_stayed(page, box: dict[str, float], resolution: tuple[int, int]) -> None:
    """Fail at once if the 3D canvas moved, resized or was drawn at another pixel ratio
    since ``box`` and ``resolution`` were read: each would move every edge, which the pixel
    comparison would read as the scene changing."""
    from her_lab.viewer.browser import canvas_box, canvas_resolution

    now_box, now_resolution = canvas_box(page), canvas_resolution(page)
    assert now_box == box, f"the canvas moved or resized: {box} -> {now_box}"
    assert now_resolution == resolution, f"the canvas's pixel ratio changed: {resolution} -> {now_resolution}"


def _only_the_block_moves(before: np.ndarray, after: np.ndarray, block: np.ndarray, rest: np.ndarray, tmp_path) -> None:
    """Between two settled frames more than 150 px of the ``block`` mask changed and under
    0.2% of ``rest``."""
    import imageio.v3 as iio

    iio.imwrite(tmp_path / "before.png", before)
    iio.imwrite(tmp_path / "after.png", after)
    changed = _changed(before, after)
    assert changed[block].sum() > 150, f"the block's screen region did not change (frames in {tmp_path})"
    assert changed[rest].mean() < 0.002, f"pixels away from the block changed: {_where(changed & rest)} (frames in {tmp_path})"


@pytest.mark.browser
def test_browser_sees_the_block_move_the_goal_centred_and_labels_apart(rec: Recording, tmp_path) -> None:
    """Live viewer, in chromium: stepping the timeline changes the pixels around the
    block (where the browser's camera projects it) and almost nowhere else; the goal
    shows in the central part of the first view; the labels are as many separate
    blobs as there are labels (overlapping boxes would merge)."""
    _need_chromium()
    from scipy import ndimage

    from her_lab.viewer.browser import canvas_resolution, chromium, wait_until_steady

    moving, s = block_moves_once(rec), 20
    with ReplayViewer(moving, port=0, camera=False) as v, chromium() as browser:
        v.configure_hindsight(set(), labels=False)
        v.set_step(s)
        page, box, before = _open_settled(browser, v.url)
        size = {"width": int(box["width"]), "height": int(box["height"])}
        pose = _client_pose(v)
        np.testing.assert_allclose(pose.position, v.scene.view.position, atol=1e-3)  # the task view first
        scene_part = np.zeros(before.shape[:2], bool)
        scene_part[:, :size["width"] - PANEL_PX] = True
        block = _region(pose, moving.ag[0, s:s + 2], size, 70)
        resolution = canvas_resolution(page)
        v.set_step(s + 1)
        after = wait_until_steady(page, box)
        _view_stayed(page, box, resolution)
        moved = _client_pose(v)  # a camera that moved would change every edge too
        np.testing.assert_array_equal(moved.position, pose.position, "the camera moved when the step changed")
        np.testing.assert_array_equal(moved.look_at, pose.look_at, "the camera moved when the step changed")
        _only_the_block_moves(before, after, block, scene_part & ~block, tmp_path)

        v.scene.goal.visible = False
        no_goal = wait_until_steady(page, box)
        v.scene.goal.visible = True
        ys, xs = np.nonzero(_changed(no_goal, wait_until_steady(page, box), 8)[:, :size["width"] - PANEL_PX])
        assert len(xs) > 50, "hiding the goal changed nothing"
        cx, cy = xs.mean() / size["width"], ys.mean() / size["height"]
        assert 0.2 < cx < 0.8 and 0.2 < cy < 0.8, f"the goal is at ({cx:.2f}, {cy:.2f}) of the screen"

    with ReplayViewer(rec, port=0, camera=False) as v, chromium() as browser:
        v.set_episode(1)
        v.configure_hindsight({"future", "final"}, k=4, labels=False)
        v.set_step(12)
        page, box, plain = _open_settled(browser, v.url)
        resolution = canvas_resolution(page)
        v.configure_hindsight(labels=True, label_strategy="future")
        v.scene.leaders.visible = False  # (a lifted label's line to its goal may cross the label below)
        labelled = wait_until_steady(page, box)
        _view_stayed(page, box, resolution)
        page.screenshot(path=str(tmp_path / "labels.png"))
        # One blob per label: dilating by 3 px joins a label's glyphs (a space is ~4 px) but
        # not two labels, which the layout keeps 10 px apart.
        blobs, n = ndimage.label(ndimage.binary_dilation(_changed(plain, labelled, 40), iterations=3))
        sizes = ndimage.sum(np.ones_like(blobs), blobs, range(1, n + 1))
        assert (sizes > 60).sum() == len(v.scene.label_texts), \
            f"{v.scene.label_texts}: blob sizes {sorted(sizes)[-8:]} (frames in {tmp_path})"


@pytest.mark.browser
def test_browser_exported_html_shows_what_the_live_viewer_shows(rec: Recording, tmp_path) -> None:
    """The exported page, in chromium: the same first view and colours as the live viewer
    at the same step, and its timeline moves the block where the camera projects it.

    The export's time field keeps one decimal (0.1 s, 2.5 steps of 0.04 s), so the block is
    moved for three steps and the page sought to steps s and s+2."""
    _need_chromium()
    from her_lab.viewer.browser import (
        canvas_box,
        canvas_resolution,
        chromium,
        dismiss_notifications,
        seek_export,
        wait_for_environment_light,
        wait_until_steady,
        with_fixed_dpr,
    )

    moving, s = block_moves_once(rec, steps=3), 20
    html = export_html(moving, tmp_path / "replay.html", hindsight=())
    with ReplayViewer(moving, port=0, camera=False) as v, chromium() as browser:
        v.configure_hindsight(set(), labels=False)
        v.set_step(s)
        page, box, live = _open_settled(browser, v.url)
        pose = _client_pose(v)

        page.goto(with_fixed_dpr(html.as_uri()))
        box = canvas_box(page)
        seek_export(page, (s + 0.5) * moving.dt)
        wait_for_environment_light(page)  # (the export draws before its light has loaded)
        wait_until_steady(page, box)
        dismiss_notifications(page)
        first = wait_until_steady(page, box)
        page.screenshot(path=str(tmp_path / "exported.png"))
        size = {"width": int(box["width"]), "height": int(box["height"])}
        block = _region(pose, moving.ag[0, s:s + 2], size, 70)
        rest = ~block
        rest[-60:] = False  # the playback bar's time changes
        resolution = canvas_resolution(page)
        seek_export(page, (s + 2.5) * moving.dt)
        after = wait_until_steady(page, box)
        _view_stayed(page, box, resolution)
        _only_the_block_moves(first, after, block, rest, tmp_path)
    same = _as_canvas(first, live.shape)
    h, w = live.shape[0] - 60, live.shape[1] - PANEL_PX  # (not the panel nor the time bar)
    diff = np.abs(live[:h, :w].astype(np.float64) - same[:h, :w]).mean()
    assert diff < 20, f"the export looks unlike the live viewer (mean |difference| {diff:.1f}), see {tmp_path}"


def _strongly_coloured(img: np.ndarray, spread: int = 80) -> int:
    """How many pixels have channels more than ``spread`` apart (a grey or washed-out
    scene has none)."""
    a = img.astype(np.int16)
    return int((a.max(axis=-1) - a.min(axis=-1) > spread).sum())


@pytest.mark.browser
def test_browser_exported_html_is_vivid_while_it_autoplays(rec: Recording, tmp_path) -> None:
    """An export opened as a new user opens it (file://, no seek, no fixedDpr) and left
    to play: its robot, goal and markers show in colour, not in a near-white veil (viser
    hid the canvas until its environment map loaded, a load that every loop restarted)."""
    _need_chromium()
    import imageio.v3 as iio

    from her_lab.viewer.browser import canvas_box, chromium, dismiss_notifications, grab

    html = export_html(rec, tmp_path / "replay.html", episode=1, hindsight=("future",))
    with chromium() as browser:
        page = browser.new_page(viewport=SMALL)
        page.goto(html.as_uri())
        box = canvas_box(page)
        dismiss_notifications(page)  # (the toast's orange bar would count as colour)
        deadline, counts = time.monotonic() + 120, []
        time.sleep(15)
        while True:  # (a busy machine's software WebGL may draw its first frame late)
            img = grab(page, box)
            counts.append(_strongly_coloured(img))
            if counts[-1] > 1000 or time.monotonic() > deadline:
                break
            time.sleep(5)
        playing = page.locator(".tabler-icon-player-pause-filled").count() == 1  # (the bar offers Pause)
    iio.imwrite(tmp_path / "playing.png", img)
    assert playing, "the export did not open playing"
    assert counts[-1] > 1000, f"a washed-out scene while playing: strongly coloured pixels {counts} ({tmp_path})"


def _as_canvas(img: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``img`` of one canvas as seen on a canvas of ``shape``: with the vertical field of
    view fixed, offsets from the centre scale with the canvas height."""
    from PIL import Image

    if img.shape[:2] == shape[:2]:
        return img
    f = shape[0] / img.shape[0]
    scaled = np.asarray(Image.fromarray(img).resize((round(img.shape[1] * f), shape[0])))
    out = np.zeros(shape, np.uint8)
    w = min(shape[1], scaled.shape[1])
    x0, x1 = (scaled.shape[1] - w) // 2, (shape[1] - w) // 2
    out[:, x1:x1 + w] = scaled[:, x0:x0 + w]
    return out


# ------------------------------------------------------------------------------ robustness
def test_a_replaced_recording_file_is_reloaded_and_a_broken_one_is_not(rec: Recording, tmp_path) -> None:
    path = rec.save(tmp_path / "push.npz")
    with ReplayViewer(rec, port=0, camera=False) as v:
        v.watch(path, interval=0.05)
        v.set_episode(1)
        v.set_step(30)
        v.play()  # replaced mid-playback
        three = record_episodes("random", "FetchPush-v4", episodes=3, seed=7)
        three.save(path)
        assert wait_for(lambda: v.reload_status.startswith("reloaded")), v.reload_status
        assert v.recording.n_episodes == 3 and len(v._gui["episode"].options) == 3
        assert v.playing  # the reload did not stop playback
        v.pause()  # (to compare the scene with a step that does not move)
        np.testing.assert_allclose(v.scene.goal.position, three.g[1, v.step], atol=1e-6)
        assert v.episode == 1  # where the learner was
        v.play()

        path.write_bytes(b"not a recording")  # e.g. a copy cut short
        assert wait_for(lambda: v.reload_status.startswith("kept the previous recording"))
        assert v.recording is not None and v.recording.n_episodes == 3
        step = v.step
        assert wait_for(lambda: v.step != step), "playback stopped after a broken file"

        record_episodes("random", "FetchReach-v4", episodes=1, seed=0).save(path)
        assert wait_for(lambda: "start another" in v.reload_status), v.reload_status
        assert v.recording.env_id == "FetchPush-v4"


@pytest.mark.browser
def test_two_browsers_connect_leave_and_come_back_mid_playback(rec: Recording, capsys) -> None:
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is missing (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    def connected() -> int:
        return len(v.server.get_clients())

    def shows_the_panel(page) -> bool:
        # minutes of allowance: two pages loading at once with software WebGL on 2 slow cores
        page.wait_for_selector("text=Episode", timeout=300_000)
        return page.get_by_text("Play", exact=True).count() + page.get_by_text("Pause", exact=True).count() > 0

    with ReplayViewer(rec, port=0, camera=False) as v, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        try:
            v.play()  # (at 1x: playback streams the scene to every page while they load)
            first, second = browser.new_page(), browser.new_page()
            first.goto(v.url)
            second.goto(v.url)
            assert shows_the_panel(first) and shows_the_panel(second)
            assert wait_for(lambda: connected() == 2, 60)
            first.close()  # a browser tab closed mid-playback
            assert wait_for(lambda: connected() == 1, 60)
            step = v.step
            assert wait_for(lambda: v.step != step), "playback stopped when a client left"
            again = browser.new_page()
            again.goto(v.url)  # and came back
            assert shows_the_panel(again)
            assert wait_for(lambda: connected() == 2, 60)
            v.pause()
            v.set_episode(1)
            v.set_step(33)
            for page in (second, again):  # both see the server's state
                page.wait_for_selector("text=33/50", timeout=60_000)
        finally:
            browser.close()
        assert v.playing is False and v.server is not None
    assert "playback stopped" not in capsys.readouterr().out


@pytest.mark.browser
def test_browser_shows_both_agents_in_the_panel(compare_viewer: ReplayViewer, pair) -> None:
    """The comparison's panel reaches a browser: both names, each agent's numbers, the step."""
    _need_chromium()
    from her_lab.viewer.browser import chromium

    v, (a, b) = compare_viewer, pair
    v.set_episode(0)
    v.set_step(5)
    with chromium() as browser:
        page = browser.new_page(viewport=SMALL)
        page.goto(v.url)
        page.wait_for_selector("text=Episode", timeout=300_000)  # (software WebGL on a busy machine: minutes)
        page.wait_for_selector("text=push.pt", timeout=300_000)
        assert page.get_by_text("zero.pt", exact=True).count() == 1
        v.set_step(33)
        page.wait_for_selector("text=33/50", timeout=300_000)
        info = page.get_by_text("A: Q =").first.inner_text(timeout=300_000)  # (the paragraph, not its bold step)
        assert f"|ag-g| = {a.distance_to_goal(0)[33]:.3f}" in info and f"|ag-g| = {b.distance_to_goal(0)[33]:.3f}" in info
