"""The replay viewer: server-side scene state, ports, GL fallback, exports, browser."""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from her_lab.her import candidate_goals
from her_lab.record import Recording, record_episodes
from her_lab.viewer import ReplayViewer, export_html, export_video, render_frames
from her_lab.viewer.camera import choose_gl_backend, probe_gl_backend, select_gl_backend
from her_lab.viewer.plot import CURSOR_RGB, EpisodePlot
from her_lab.viewer.scene import reward_colors

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run", "--disable-quic"]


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


def body_position(viewer: ReplayViewer, body: str) -> np.ndarray:
    """Where mjviser's batched handle draws ``body`` (server-side state)."""
    model = viewer.scene.env.unwrapped.model
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    for group in viewer.scene.mj._mesh_groups:
        hits = np.flatnonzero(group.body_ids == body_id)
        if hits.size:
            return np.asarray(group.handle.batched_positions)[hits[0]]
    raise KeyError(body)


@pytest.mark.parametrize("step", [0, 17, 50])
def test_set_step_moves_the_scene_to_the_recorded_positions(viewer: ReplayViewer, rec: Recording, step: int) -> None:
    viewer.set_episode(1)
    viewer.set_step(step)
    assert (viewer.episode, viewer.step) == (1, step)
    np.testing.assert_allclose(body_position(viewer, "object0"), rec.achieved_goal[1, step], atol=1e-5)
    np.testing.assert_allclose(viewer.scene.goal.position, rec.desired_goal[1, step], atol=1e-6)
    np.testing.assert_allclose(viewer.scene.achieved.position, rec.achieved_goal[1, step], atol=1e-6)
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
        goals, _ = candidate_goals(rec.achieved_goal[1], 12, strategy, 5, viewer.marker_rng(strategy),
                                   other_episodes=rec.achieved_goal)
        np.testing.assert_allclose(viewer.scene.marker_positions(strategy), goals, atol=1e-6)
    viewer.configure_hindsight({"final", "future", "episode"})
    assert viewer.scene.marker_positions("random") is None and not viewer._gui["strategy_random"].value
    assert viewer.k == 5 and viewer._gui["strategy_final"].value
    viewer.set_step(rec.horizon)  # the final state starts no transition: no markers
    assert viewer.scene.marker_positions("future") is None
    viewer.configure_hindsight({"final", "future", "episode", "random"})
    with pytest.raises(ValueError, match="unknown strategies"):
        viewer.configure_hindsight({"fancy"})


def test_controls_need_a_started_viewer(rec: Recording) -> None:
    with pytest.raises(RuntimeError, match="start"):
        ReplayViewer(rec, port=0).set_step(3)


def test_reward_colors() -> None:
    np.testing.assert_array_equal(reward_colors(np.array([0.0, -1.0])), [[40, 200, 60], [220, 40, 40]])


def test_panel_plot_has_a_cursor(rec: Recording) -> None:
    plot = EpisodePlot(rec.q_values[0], rec.distance_to_goal(0), rec.rewards[0], rec.distance_threshold)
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
        goal = rec.desired_goal[0, 0] + np.array([0.05, 0.0, 0.0])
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


# ------------------------------------------------------------------------------ browser
def _main_canvas(page):
    """The largest canvas on the page (viser also adds a 0 x 0 one)."""
    page.wait_for_selector("canvas", timeout=60_000)
    areas = page.evaluate("Array.from(document.querySelectorAll('canvas')).map(c => c.width * c.height)")
    return page.locator("canvas").nth(int(np.argmax(areas)))


def _variance_when_drawn(locator, timeout: float = 240.0) -> float:
    """Pixel variance of the element's screenshot, polled until the scene is drawn.
    Software WebGL on a busy machine needs tens of seconds, and the viser client fades
    the scene in over many frames (each screenshot slows it down, so poll rarely)."""
    import imageio.v3 as iio

    deadline, var = time.monotonic() + timeout, 0.0
    while time.monotonic() < deadline:
        var = float(iio.imread(locator.screenshot()).astype(np.float64)[..., :3].var())
        if var > 100.0:
            break
        time.sleep(6.0)
    return var


@pytest.mark.browser
def test_browser_renders_viewer_and_exported_html(viewer: ReplayViewer, rec: Recording, tmp_path) -> None:
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is missing (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    viewer.set_episode(0)
    viewer.set_step(25)
    html = export_html(rec, tmp_path / "replay.html")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            page.goto(viewer.url)
            assert _variance_when_drawn(_main_canvas(page)) > 100.0
            page.screenshot(path=str(tmp_path / "viewer.png"))
            for text in ("Episode", "Play", "Speed", "Step", "HER"):
                assert page.get_by_text(text, exact=True).count() > 0, text
            page.goto(html.as_uri())
            var = _variance_when_drawn(_main_canvas(page))
            page.screenshot(path=str(tmp_path / "exported.png"))
            assert var > 100.0, f"exported replay looks blank, see {tmp_path / 'exported.png'}"
        finally:
            browser.close()


# ------------------------------------------------------------------------------ robustness
def _wait_for(condition, timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return False


def test_a_replaced_recording_file_is_reloaded_and_a_broken_one_is_not(rec: Recording, tmp_path) -> None:
    path = rec.save(tmp_path / "push.npz")
    with ReplayViewer(rec, port=0, camera=False) as v:
        v.watch(path, interval=0.05)
        v.set_episode(1)
        v.set_step(30)
        v.play()  # replaced mid-playback
        three = record_episodes("random", "FetchPush-v4", episodes=3, seed=7)
        three.save(path)
        assert _wait_for(lambda: v.reload_status.startswith("reloaded")), v.reload_status
        assert v.recording.n_episodes == 3 and len(v._gui["episode"].options) == 3
        assert v.playing  # the reload did not stop playback
        v.pause()  # (to compare the scene with a step that does not move)
        np.testing.assert_allclose(v.scene.goal.position, three.desired_goal[1, v.step], atol=1e-6)
        assert v.episode == 1  # where the learner was
        v.play()

        path.write_bytes(b"not a recording")  # e.g. a copy cut short
        assert _wait_for(lambda: v.reload_status.startswith("kept the previous recording"))
        assert v.recording is not None and v.recording.n_episodes == 3
        step = v.step
        assert _wait_for(lambda: v.step != step), "playback stopped after a broken file"

        record_episodes("random", "FetchReach-v4", episodes=1, seed=0).save(path)
        assert _wait_for(lambda: "start another" in v.reload_status), v.reload_status
        assert v.recording.env_id == "FetchPush-v4"


@pytest.mark.browser
def test_two_browsers_connect_leave_and_come_back_mid_playback(rec: Recording, capsys) -> None:
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is missing (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    def connected() -> int:
        return len(v.server.get_clients())

    def shows_the_panel(page) -> bool:
        page.wait_for_selector("text=Episode", timeout=120_000)
        return page.get_by_text("Play", exact=True).count() + page.get_by_text("Pause", exact=True).count() > 0

    with ReplayViewer(rec, port=0, camera=False) as v, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        try:
            v.speed = 4.0
            v.play()
            first, second = browser.new_page(), browser.new_page()
            first.goto(v.url)
            second.goto(v.url)
            assert shows_the_panel(first) and shows_the_panel(second)
            assert _wait_for(lambda: connected() == 2, 60)
            first.close()  # a browser tab closed mid-playback
            assert _wait_for(lambda: connected() == 1, 60)
            step = v.step
            assert _wait_for(lambda: v.step != step), "playback stopped when a client left"
            again = browser.new_page()
            again.goto(v.url)  # and came back
            assert shows_the_panel(again)
            assert _wait_for(lambda: connected() == 2, 60)
            v.pause()
            v.set_episode(1)
            v.set_step(33)
            for page in (second, again):  # both see the server's state
                page.wait_for_selector("text=33/50", timeout=60_000)
        finally:
            browser.close()
        assert v.playing is False and v.server is not None
    assert "playback stopped" not in capsys.readouterr().out
