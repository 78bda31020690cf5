"""Tests of the interactive viewer, driven headless with synthetic pygame events."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pygame

from qlwr.cli import main
from qlwr.presets import load_preset
from qlwr.sim.arena import list_arenas, load_arena
from qlwr.sim.draw import RAY, ROBOT, ROBOT_BUMPED
from qlwr.sim.simulator import Simulator
from qlwr.viewer import SPEED_LADDER, ViewerApp
from qlwr.viewer import controllers as C
from qlwr.viewer import recorder as R
from qlwr.viewer.panel import KEYS, PANEL_BG, PANEL_WIDTH_PX
from qlwr.viewer.trail import Trail

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def _dummy_sdl(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


@pytest.fixture
def no_control(monkeypatch):
    """Pretend ``qlwr.control`` is not installed (yet)."""
    monkeypatch.setattr(C, "_control_loader", lambda: None)


@pytest.fixture
def app(tmp_path) -> ViewerApp:
    a = ViewerApp("arena1", "random", seed=3, out_dir=tmp_path)
    yield a
    a.close()


def key(k: int, unicode: str = "") -> pygame.event.Event:
    return pygame.event.Event(pygame.KEYDOWN, key=k, mod=0, unicode=unicode)


def press(app: ViewerApp, pos) -> None:
    app.handle_event(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=pos, button=1))


def motion(app: ViewerApp, pos) -> None:
    app.handle_event(pygame.event.Event(pygame.MOUSEMOTION, pos=pos, rel=(0, 0), buttons=(1, 0, 0)))


def release(app: ViewerApp, pos) -> None:
    app.handle_event(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=pos, button=1))


def colour_count(frame: np.ndarray, colour, rect=None) -> int:
    if rect is not None:
        x, y, w, h = rect
        frame = frame[y : y + h, x : x + w]
    return int(np.all(frame == np.asarray(colour, dtype=np.uint8), axis=-1).sum())


def free_point(arena_name: str = "arena1", seed: int = 0, margin: float = 0.4):
    arena = load_arena(arena_name)
    x, y, _ = arena.sample_free_poses(np.random.default_rng(seed), 1, 0.085, margin=margin)[0]
    return float(x), float(y)


# --------------------------------------------------------------------------- stepping


def test_update_follows_speed_and_carries_fractions(app):
    app.set_speed_index(SPEED_LADDER.index(100.0))
    assert app.update(0.25) == 25
    assert app.steps == 25
    assert app.update(0.004) + app.update(0.004) + app.update(0.004) == 1  # 1.2 steps owed
    app.set_speed_index(0)  # a snail's pace: one step a second
    assert app.speed == 1.0
    assert sum(app.update(1 / 30) for _ in range(29)) == 0
    assert sum(app.update(1 / 30) for _ in range(2)) == 1


def test_pause_stops_steps_and_single_step_advances_one(app):
    app.handle_event(key(pygame.K_SPACE))
    assert app.paused
    before = app.steps
    assert app.update(0.2) == 0
    assert app.steps == before
    app.handle_event(key(pygame.K_PERIOD))
    assert app.steps == before + 1
    app.handle_event(key(pygame.K_RIGHT))
    assert app.steps == before + 2
    app.handle_event(key(pygame.K_SPACE))
    assert not app.paused
    assert app.update(0.1) == 10
    app.handle_event(key(0, unicode="."))  # while running: pauses, then steps one
    assert app.paused and app.steps == before + 13


def test_speed_ladder_keys(app):
    assert SPEED_LADDER[0] == 1.0 and math.isinf(SPEED_LADDER[-1])
    assert list(SPEED_LADDER) == sorted(SPEED_LADDER)
    assert app.speed == 100.0
    i = app.speed_index
    app.handle_event(key(pygame.K_UP))
    app.handle_event(key(pygame.K_PLUS))
    app.handle_event(key(pygame.K_EQUALS))
    assert app.speed_index == i + 3
    app.handle_event(key(pygame.K_DOWN))
    app.handle_event(key(pygame.K_MINUS))
    assert app.speed_index == i + 1
    for _ in range(len(SPEED_LADDER)):
        app.handle_event(key(pygame.K_MINUS))
    assert app.speed == 1.0
    for _ in range(len(SPEED_LADDER)):
        app.handle_event(key(pygame.K_UP))
    assert math.isinf(app.speed)
    app.frame_budget_s = 0.02
    n = app.update(1 / 30)
    assert n > 100  # as many as fit in the frame budget
    assert app.steps == n


def test_viewer_steps_like_the_simulator(tmp_path):
    app = ViewerApp("arena2", "forward", seed=5, out_dir=tmp_path)
    preset = load_preset()  # the viewer's robot is the default preset's
    sim = Simulator("arena2", preset.robot, preset.sensors, seed=5)
    assert np.allclose(app.pose, sim.pose)
    app.advance(300)
    collisions = sum(sim.step(0)[1] for _ in range(300))
    assert app.pose == pytest.approx(sim.pose, abs=0)
    assert app.collisions == collisions
    assert app.last_action == 0
    assert int(app.heat.sum()) == 300


def test_measured_rate_is_reported(app, monkeypatch):
    monkeypatch.setattr("qlwr.viewer.stepping.RATE_WINDOW_S", 0.0)
    app.update(0.2)
    assert app.measured_rate > 0
    assert app.panel_info().measured == app.measured_rate


# --------------------------------------------------------------------------- drawing


def test_rays_toggle_changes_frame(app):
    arena = app.arena_rect
    on = app.render()
    assert colour_count(on, RAY, arena) > 50
    app.handle_event(key(pygame.K_r))
    assert not app.show_rays
    assert colour_count(app.render(), RAY, arena) == 0
    app.handle_event(key(pygame.K_r))
    assert colour_count(app.render(), RAY, arena) > 50


def test_trail_and_heat_toggles(app):
    app.advance(2000)
    app.handle_event(key(pygame.K_r))
    plain = app.render()
    app.handle_event(key(pygame.K_h))
    assert app.show_heat
    heated = app.render()
    assert np.any(plain != heated)
    app.handle_event(key(pygame.K_t))
    assert not app.show_trail
    assert int(app.heat.sum()) == 2000


def test_frame_size_and_panel(app):
    frame = app.render()
    w, h = app.frame_size
    assert frame.shape == (h, w, 3) and frame.dtype == np.uint8
    assert w == 600 + PANEL_WIDTH_PX
    x, _, pw, _ = app.panel_rect
    assert x == 600 and pw == PANEL_WIDTH_PX


def test_keys_are_shown_in_the_panel(app):
    shown = " ".join(k for k, _ in KEYS)
    for k in ("space", ".", "right", "+", "-", "up", "down", "r", "t", "h", "c", "a", "s"):
        assert k in shown.split() or k in shown
    assert {"v", "q or Esc", "mouse"} <= {k for k, _ in KEYS}
    frame = app.render()
    px, py, _, _ = app.panel_rect
    hx, hy, hw, hh = app.panel.help_rect
    assert hh >= 15 * (len(KEYS) - 1)
    region = frame[py + hy : py + hy + hh, px + hx : px + hx + hw]
    assert region.size and np.any(np.any(region != np.asarray(PANEL_BG, np.uint8), axis=-1))


def test_bump_flashes_red(tmp_path):
    app = ViewerApp("arena1", "forward", seed=0, out_dir=tmp_path)
    for _ in range(20):
        app.advance(200)
        if app.collisions:
            break
    assert app.collisions > 0
    frame = app.render()
    cx, cy = app.renderer.to_px(*app.pose[:2])
    box = (cx - 8, cy - 8, 17, 17)
    assert colour_count(frame, ROBOT_BUMPED, box) > 50
    assert len(app.markers) >= 1


# --------------------------------------------------------------------------- mouse


def test_click_places_robot_where_clicked(app):
    x, y = free_point()
    pos = app.renderer.to_px(x, y)
    press(app, pos)
    assert app.dragging
    px_m = 1.0 / app.renderer.scale
    assert app.pose[0] == pytest.approx(x, abs=px_m)
    assert app.pose[1] == pytest.approx(y, abs=px_m)
    assert app.update(0.5) == 0  # held while the button is down
    release(app, pos)
    assert not app.dragging
    frame = app.render()
    box = (pos[0] - 6, pos[1] - 6, 13, 13)
    assert colour_count(frame, ROBOT, box) > 80


@pytest.mark.parametrize(("dx", "dy", "deg"), [(30, -30, 45.0), (-40, 0, 180.0), (0, 40, -90.0)])
def test_drag_sets_heading(app, dx, dy, deg):
    x, y = free_point(seed=1)
    p = app.renderer.to_px(x, y)
    press(app, p)
    motion(app, (p[0] + dx // 2, p[1] + dy // 2))
    motion(app, (p[0] + dx, p[1] + dy))
    release(app, (p[0] + dx, p[1] + dy))
    th = math.degrees(app.pose[2])
    assert min(abs(th - deg), 360 - abs(th - deg)) < 1e-6
    assert app.pose[:2] == pytest.approx(app.renderer.to_m(*p))


def test_tiny_drag_keeps_heading(app):
    x, y = free_point(seed=2)
    theta = app.pose[2]
    p = app.renderer.to_px(x, y)
    press(app, p)
    release(app, (p[0] + 1, p[1] + 1))
    assert app.pose[2] == pytest.approx(theta)


def test_placing_on_an_obstacle_is_refused(app):
    obstacle = app.sim.arena.obstacles[0]
    inside = obstacle.mean(axis=0)
    assert not app.sim.arena.is_free(inside, 0.0)
    before = app.pose
    press(app, app.renderer.to_px(*inside))
    assert app.pose == before
    assert not app.dragging
    assert "can't place" in app.message
    release(app, app.renderer.to_px(*inside))
    assert app.pose == before


def test_click_in_panel_is_ignored(app):
    before = app.pose
    press(app, (app.panel_rect[0] + 20, 300))
    assert app.pose == before and not app.dragging


# --------------------------------------------------------------------------- controllers


def test_builtin_controllers():
    a = C.RandomController(seed=1)
    b = C.RandomController(seed=1)
    obs = np.zeros(8)
    seq = [a(obs) for _ in range(5000)]
    assert seq == [b(obs) for _ in range(5000)]
    assert set(seq) == {0, 1, 2, 3}
    assert C.ForwardController()(obs) == 0


@pytest.mark.usefixtures("no_control")
@pytest.mark.parametrize("spec", ["table", "lwr"])
def test_trained_controller_without_control_package(spec):
    with pytest.raises(ValueError, match=f"controller '{spec}' needs a trained .*qlwr train"):
        C.make_controller(spec)


@pytest.mark.usefixtures("no_control")
def test_unknown_controller_path():
    with pytest.raises(ValueError, match="no such file"):
        C.make_controller("/no/such/controller.npz")


@pytest.mark.usefixtures("no_control")
def test_controller_cycle_skips_untrained(app):
    assert app.controller_name == "random"
    app.advance(10)
    app.handle_event(key(pygame.K_c))
    assert app.controller_name == "forward"
    assert app.steps == 0
    app.advance(5)
    assert app.last_action == 0
    app.handle_event(key(pygame.K_c))  # table and lwr are not trained: back to random
    assert app.controller_name == "random"
    assert "table" in app.message


class _FakeTrained:
    name = "table"

    def __call__(self, obs):
        return 2

    def q_values(self, obs):
        return np.array([1.0, 2.0, 3.5, -4.0])

    def state_of(self, obs):
        return 42


def test_loaded_controller_feeds_the_panel(monkeypatch, tmp_path):
    seen = []
    monkeypatch.setattr(
        C, "_control_loader", lambda: lambda spec: seen.append(spec) or _FakeTrained()
    )
    app = ViewerApp("arena1", "table", seed=0, out_dir=tmp_path)
    assert seen == ["table"]
    info = app.panel_info()
    assert info.table_q.tolist() == [1.0, 2.0, 3.5, -4.0]
    assert info.lwr_q is None
    assert info.state == 42
    assert info.next_action == 2
    app.step_once()
    assert app.last_action == 2


def test_qsource_fills_both_rows(app):
    class Source:
        def table_q(self, obs):
            return np.arange(4.0)

        def lwr_q(self, obs):
            return -np.arange(4.0)

    info = app.panel_info()
    assert info.table_q is None and info.lwr_q is None
    app.qsource = Source()
    info = app.panel_info()
    assert info.table_q.tolist() == [0, 1, 2, 3] and info.lwr_q.tolist() == [0, -1, -2, -3]


def test_failing_controller_pauses_with_message(monkeypatch, tmp_path):
    def broken(obs):
        raise RuntimeError("boom")

    monkeypatch.setattr(C, "_control_loader", lambda: lambda spec: broken)
    app = ViewerApp("arena1", "table", seed=0, out_dir=tmp_path)
    assert app.update(0.5) == 0
    assert app.paused and "boom" in app.message
    app.render()  # still draws


# --------------------------------------------------------------------------- arenas


def test_arena_cycle(app):
    names = list_arenas()
    assert app.sim.arena.name == names[0]
    app.advance(20)
    app.handle_event(key(pygame.K_a))
    assert app.sim.arena.name == names[1]
    assert app.steps == 0 and int(app.heat.sum()) == 0
    assert app.sim.arena.is_free(app.pose[:2], 0.085)
    assert app.render().shape[:2] == (app.frame_size[1], app.frame_size[0])
    for _ in range(len(names) - 1):
        app.handle_event(key(pygame.K_a))
    assert app.sim.arena.name == names[0]


def test_start_pose_must_be_free(tmp_path):
    with pytest.raises(ValueError, match="not free"):
        ViewerApp("arena1", "forward", pose=(-10.0, -10.0, 0.0), out_dir=tmp_path)


# --------------------------------------------------------------------------- files


def test_screenshot_key_writes_png(app, tmp_path):
    app.handle_event(key(pygame.K_s))
    app.handle_event(key(pygame.K_s))
    files = sorted(tmp_path.glob("*.png"))
    assert len(files) == 2  # never overwritten
    assert files[0].read_bytes()[:8] == PNG_MAGIC
    img = pygame.image.load(str(files[0]))
    assert img.get_size() == app.frame_size
    assert "saved" in app.message


def test_gif_recording_by_key(app, tmp_path, monkeypatch):
    monkeypatch.setattr("qlwr.viewer.capture.ffmpeg_available", lambda: False)
    app.handle_event(key(pygame.K_v))
    assert app.recorder is not None
    for _ in range(8):
        app.tick(dt=1 / 30)
    app.handle_event(key(pygame.K_v))
    assert app.recorder is None
    gifs = list(tmp_path.glob("*.gif"))
    assert len(gifs) == 1
    iio = pytest.importorskip("imageio.v3")
    frames = iio.imread(gifs[0], index=None)
    assert frames.shape[0] > 1
    assert frames.shape[1:3] == (app.frame_size[1], app.frame_size[0])


def test_recorder_mp4_without_ffmpeg(tmp_path, monkeypatch):
    monkeypatch.setattr(R, "ffmpeg_available", lambda: False)
    with pytest.raises(ValueError, match="imageio-ffmpeg"):
        R.Recorder(tmp_path / "run.mp4")
    rec = R.Recorder(tmp_path / "run.mp4", fallback_to_gif=True)
    assert rec.path.suffix == ".gif" and "imageio-ffmpeg" in rec.note
    rec.add(np.zeros((10, 12, 3), np.uint8))
    rec.add(np.full((10, 12, 3), 200, np.uint8))
    with pytest.raises(ValueError, match="differs"):
        rec.add(np.zeros((11, 12, 3), np.uint8))
    assert rec.close().exists()
    with pytest.raises(ValueError, match="suffix"):
        R.Recorder(tmp_path / "run.avi")


def test_recorder_stops_at_frame_limit(tmp_path):
    rec = R.Recorder(tmp_path / "x.gif", max_frames=2)
    assert rec.add(np.zeros((4, 4, 3), np.uint8)) and rec.add(np.zeros((4, 4, 3), np.uint8))
    assert rec.full and not rec.add(np.zeros((4, 4, 3), np.uint8))
    rec.close()


def test_trail_ring_buffer():
    t = Trail(5)
    for k in range(4):
        t.extend(np.array([[k, k]] * 3, dtype=float))
    a = t.array()
    assert a.shape == (5, 2) and a[:, 0].tolist() == [2, 2, 3, 3, 3]
    t.clear()
    assert len(t) == 0


def test_quit_keys(app):
    app.handle_event(key(pygame.K_q))
    assert not app.running and app.tick(dt=0.1) is False
    other = ViewerApp("arena1", "forward", out_dir=app.out_dir)
    other.handle_event(key(pygame.K_ESCAPE))
    assert not other.running


def test_window_mode_with_dummy_driver(tmp_path):
    win = ViewerApp("arena1", "forward", headless=False, out_dir=tmp_path)
    try:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE, mod=0))
        assert win.tick(dt=0.1)
        assert win.paused
        pygame.event.post(pygame.event.Event(pygame.QUIT))
        assert win.tick(dt=0.1) is False
    finally:
        win.close()


# --------------------------------------------------------------------------- CLI


def test_cli_headless_screenshot_and_gif(tmp_path, capsys):
    png = tmp_path / "shot.png"
    gif = tmp_path / "run.gif"
    argv = ["view", "--headless", "--steps", "300", "--screenshot", str(png)]
    argv += ["--controller", "forward", "--arena", "arena2", "--seed", "1", "--record", str(gif)]
    assert main([*argv, "--frame-steps", "100"]) == 0
    out = capsys.readouterr().out
    assert "300 steps" in out and f"wrote {png}" in out and "4 frames" in out
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert pygame.image.load(str(png)).get_size() == (600 + PANEL_WIDTH_PX, 600)
    preset = load_preset()
    sim = Simulator("arena2", preset.robot, preset.sensors, seed=1)
    for _ in range(300):
        sim.step(0)
    x, y, _ = sim.pose
    assert f"pose ({x:.3f}, {y:.3f}" in out


@pytest.mark.usefixtures("no_control")
def test_cli_errors(capsys, tmp_path):
    assert main(["view", "--headless", "--controller", "table"]) == 2
    assert "qlwr train" in capsys.readouterr().err
    assert main(["view", "--steps", "10"]) == 2
    assert "--headless" in capsys.readouterr().err
    assert main(["view", "--headless", "--record", str(tmp_path / "x.avi")]) == 2
    assert main(["view", "--headless", "--speed", "fast"]) == 2


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("shot.tga", "--screenshot shot.tga: expected a file name ending in .png"),
        ("qtable.npz", "expected a file name ending in .png"),
        ("record.png", "--screenshot record.png: an existing file that is not a PNG image"),
    ],
)
def test_a_screenshot_never_replaces_another_file(tmp_path, monkeypatch, capsys, name, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "qtable.npz").write_bytes(b"PK\x03\x04 a Q-table")
    (tmp_path / "record.png").write_text("{}")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    argv = ["view", "--headless", "--steps", "10", "--controller", "forward"]
    assert main([*argv, "--screenshot", name]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_screenshot_replaces_an_earlier_one_whole(tmp_path, capsys):
    png = tmp_path / "shot.png"
    argv = ["view", "--headless", "--steps", "10", "--controller", "forward"]
    for _ in range(2):
        assert main([*argv, "--screenshot", str(png)]) == 0
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot.png"]  # no temporary left
