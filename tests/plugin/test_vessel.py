"""The vessel workflow in a real (shown, Xvfb) viewer: CPR in the flat canvas, cross-sections
following slider / CPR / steps, lumen profile, centerline layer. Answers from the core run
independently on the same arrays and transforms."""

import itertools
import threading
from types import SimpleNamespace

import numpy as np
import pytest
from _plugin_refs import threads_of_calls
from scipy.spatial import cKDTree

from napari_curved_sections import MarkerCurve
from napari_curved_sections.plugin import vessel
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.metadata import role_of
from napari_curved_sections.vessel import cross_section, lumen_profile, straighten

SCALE = np.array([1.0, 0.8, 0.9])
AXIS = np.array([[12.0, 8.0, 6.0], [14.0, 16.0, 20.0], [16.0, 20.0, 36.0], [18.0, 18.0, 44.0]])
R = 4.0


def _tube(shape=(32, 40, 56)):
    curve = MarkerCurve(AXIS)
    axes = [np.arange(n) * s for n, s in zip(shape, SCALE, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    d, _ = cKDTree(curve(np.linspace(0, 1, 3000))).query(
        grid.reshape(-1, 3), distance_upper_bound=9
    )
    d = np.minimum(d, 9.0).reshape(shape)
    image = (100.0 * np.clip(R + 1.0 - d, 0, 2) + grid[..., 2]).astype(np.float32)
    return curve, image, (d <= R).astype(np.uint8)


@pytest.fixture
def env(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    curve, image, labels = _tube()
    vol = viewer.add_image(image, scale=SCALE, name="vol")
    lab = viewer.add_labels(labels, scale=SCALE, name="lumen labels")
    cl = api.add_marker_curve(viewer, AXIS, name="axis")
    yield SimpleNamespace(viewer=viewer, vol=vol, lab=lab, cl=cl, curve=curve, image=image,
                          labels=labels)  # fmt: skip
    fa.close_flat_views(viewer)


def test_cpr_in_the_flat_canvas_matches_the_core_and_follows_edits(env):
    cpr = vessel.add_straightened_cpr(env.viewer, "axis", "vol", width=16.0, pixel_size=0.5)
    ref = straighten(env.curve, env.image, width=16.0, pixel_size=0.5, scale=SCALE)
    np.testing.assert_allclose(cpr.layer.data, ref.data)
    np.testing.assert_allclose(cpr.layer.scale, [ref.pixel_size] * 2)
    np.testing.assert_allclose(cpr.layer.translate, ref.origin)
    assert cpr.layer in fa.flat_canvas(env.viewer).flat_viewer.layers
    cpr.set_angle(45.0)
    turned = straighten(env.curve, env.image, width=16.0, pixel_size=0.5, scale=SCALE, angle=45)
    np.testing.assert_allclose(cpr.layer.data, turned.data)
    # canvas position (s, l) -> world on the curve's frame
    ref_world = turned.to_world(10.0 / turned.pixel_size, turned.shape[1] // 2)
    np.testing.assert_allclose(cpr.world_at((10.0, 0.0)), ref_world, atol=1e-9)
    # moving a control point re-straightens
    env.cl.data = AXIS[:3]
    short = straighten(MarkerCurve(AXIS[:3]), env.image, width=16.0, pixel_size=0.5,
                       scale=SCALE, angle=45)  # fmt: skip
    assert cpr.layer.data.shape == short.data.shape
    np.testing.assert_allclose(cpr.layer.data, short.data)


def test_a_click_on_the_cpr_moves_the_3d_plane_as_a_flat_view_click_does(env):
    """The CPR's copy of the flat view's mark lost the plane move (issue 21): a click on a
    CPR left the volume's 3D plane where it was."""
    env.vol.depiction = "plane"
    env.vol.plane.position = (1.0, 1.0, 1.0)
    cpr = vessel.add_straightened_cpr(env.viewer, "axis", "vol", width=16.0, pixel_size=0.5)
    ref = straighten(env.curve, env.image, width=16.0, pixel_size=0.5, scale=SCALE)
    pos = (10.0, 2.0)  # canvas (s, l)
    rc = ref.pixel_at(pos)
    world = ref.to_world(*rc)
    info = cpr.pick(pos)
    np.testing.assert_allclose(info["world"], world, atol=1e-9)
    # the plane goes through the picked voxel (data coordinates: world / scale)
    np.testing.assert_allclose(env.vol.plane.position, world / SCALE, atol=1e-9)
    step = SCALE  # the slider snaps to steps
    assert np.all(np.abs(np.asarray(env.viewer.dims.point[-3:]) - world) <= step / 2 + 1e-9)


def test_cross_sections_follow_slider_steps_and_the_cpr(env):
    cpr = vessel.add_straightened_cpr(env.viewer, "axis", "vol", width=16.0, pixel_size=0.5)
    xs = vessel.add_cross_sections(
        env.viewer, "axis", "vol", size=14.0, pixel_size=0.4, labels_layer="lumen labels",
        cpr=cpr, step=0.5,
    )  # fmt: skip
    s = 0.4 * env.curve.length
    xs.set_position(s)
    ref = cross_section(env.curve, env.image, s, size=14.0, pixel_size=0.4, scale=SCALE)
    np.testing.assert_allclose(xs.layer.data, ref.data)
    np.testing.assert_allclose(xs.layer.translate, ref.origin)
    np.testing.assert_allclose(xs.marker_layer.data[0], ref.point, atol=1e-9)
    np.testing.assert_allclose(cpr.cursor_layer.data[0][:, 0], [s, s])
    assert xs.slider.value() == round(0.4 * xs._SLIDER_STEPS)
    # the lumen contour is the labels' disk: about πR² at 0.4 mm pixels
    area = xs.lumen_layer.data.sum() * 0.4**2
    assert area == pytest.approx(np.pi * R**2, rel=0.15)
    xs.step(+2)
    assert xs.s == pytest.approx(s + 1.0)
    xs.slider.setValue(250)  # sampled off the UI thread: on screen once it is ready
    assert xs.wait()
    assert xs.s == pytest.approx(0.25 * env.curve.length)
    # the mouse over the CPR at canvas row s' moves the section there
    event = SimpleNamespace(position=(7.5, 1.0))
    xs._on_cpr_move(cpr.layer, event)
    assert xs.wait()
    assert xs.s == pytest.approx(7.5)
    # profile: the core's lumen_profile on the labels, with its cursor at s
    p = lumen_profile(env.curve, env.labels, 1, step=2.0, size=14.0, scale=SCALE)
    np.testing.assert_allclose(xs.profile["area"], p["area"])
    assert list(xs._cursor.get_xdata()) == [7.5, 7.5]
    n_layers = len(env.viewer.layers)
    xs.close()
    assert len(env.viewer.layers) == n_layers - 1


def test_a_slider_drag_shows_the_latest_position(env, qtbot):
    """Positions requested faster than sections are sampled: the waiting one is replaced
    by the newest, and the last one asked for is what ends on screen (with its lumen)."""
    xs = vessel.add_cross_sections(
        env.viewer, "axis", "vol", size=14.0, pixel_size=0.4, labels_layer="lumen labels"
    )
    shown = []
    original = xs._show
    xs._show = lambda s, sec, lumen, **kw: (shown.append(s), original(s, sec, lumen, **kw))
    for value in range(100, 400, 10):  # a drag: 30 positions, no event processed between
        xs.slider.setValue(value)
    assert xs.busy
    assert xs.wait()
    last = 0.39 * env.curve.length
    assert shown[-1] == pytest.approx(last) and len(shown) < 30
    ref = cross_section(env.curve, env.image, last, size=14.0, pixel_size=0.4, scale=SCALE)
    np.testing.assert_allclose(xs.layer.data, ref.data)
    np.testing.assert_allclose(xs.marker_layer.data[0], ref.point, atol=1e-9)
    lumen = cross_section(env.curve, (env.labels == 1), last, size=14.0, pixel_size=0.4,
                          scale=SCALE)  # fmt: skip
    np.testing.assert_array_equal(xs.lumen_layer.data, lumen.data >= 0.5)
    assert xs.slider.value() == 390
    xs.close()


def test_a_viewer_closed_while_cross_sections_are_prepared_is_left_alone(
    make_napari_viewer, qtbot
):
    """Closed before the worker returns: the staged turns dock nothing into the closed
    window (they raised in the Qt event loop, napari's window being gone)."""
    viewer = make_napari_viewer(show=True)
    _curve, image, labels = _tube()
    viewer.add_image(image, scale=SCALE, name="vol")
    viewer.add_labels(labels, scale=SCALE, name="lumen labels")
    api.add_marker_curve(viewer, AXIS, name="axis")
    xs = vessel.add_cross_sections(
        viewer, "axis", "vol", size=14.0, pixel_size=0.4, labels_layer="lumen labels",
        asynchronous=True,
    )  # fmt: skip
    viewer.close()
    assert xs.wait(60) and not xs.busy
    qtbot.wait(3000)  # the worker's result, if it comes, is dropped: nothing docks
    assert getattr(xs, "dock", None) is None and not xs.ready


def test_asynchronous_cross_sections_are_prepared_in_a_worker(env, monkeypatch):
    """The widget's form: returned at once, the profile and first section computed in a
    worker thread, the panel docked when they are ready; a position asked for meanwhile
    is where it ends."""
    import threading

    threads = threads_of_calls(monkeypatch, vessel, "lumen_profile")
    n_docks = len(env.viewer.window.dock_widgets)
    s0 = 0.3 * env.curve.length
    xs = vessel.add_cross_sections(
        env.viewer, "axis", "vol", size=14.0, pixel_size=0.4, labels_layer="lumen labels",
        position=s0, asynchronous=True,
    )  # fmt: skip
    assert not xs.ready and xs.busy and xs.layer is None
    assert xs.wait() and xs.ready
    assert threads and threads[0] is not threading.main_thread()
    assert len(env.viewer.window.dock_widgets) == n_docks + 1
    ref = cross_section(env.curve, env.image, s0, size=14.0, pixel_size=0.4, scale=SCALE)
    np.testing.assert_allclose(xs.layer.data, ref.data)
    np.testing.assert_allclose(xs.marker_layer.data[0], ref.point, atol=1e-9)
    p = lumen_profile(env.curve, env.labels, 1, step=1.6, size=14.0, scale=SCALE)
    np.testing.assert_allclose(xs.profile["area"], p["area"])
    xs.close()
    # asked for while it is prepared: the latest request is what ends on screen
    xs = vessel.add_cross_sections(env.viewer, "axis", "vol", size=14.0, pixel_size=0.4,
                                   asynchronous=True)  # fmt: skip
    for f in (0.2, 0.5, 0.7):
        xs.request_position(f * env.curve.length)
    assert xs.wait() and xs.s == pytest.approx(0.7 * env.curve.length)
    ref = cross_section(env.curve, env.image, xs.s, size=14.0, pixel_size=0.4, scale=SCALE)
    np.testing.assert_allclose(xs.layer.data, ref.data)
    xs.close()
    with pytest.raises(ValueError, match="position must lie in"):
        vessel.add_cross_sections(env.viewer, "axis", "vol", position=1e6, asynchronous=True)
    assert len(env.viewer.window.dock_widgets) == n_docks


def _on_screen(xs) -> dict:
    """What a cross-section panel shows, to compare two of them."""
    return {
        "section": np.array(xs.layer.data),
        "place": (tuple(xs.layer.scale), tuple(xs.layer.translate)),
        "lumen": np.array(xs.lumen_layer.data),
        "marker": np.array(xs.marker_layer.data),
        "area": np.array(xs.profile["area"]),
        "visible": (
            xs.layer.visible,
            xs.lumen_layer.visible,
            xs.marker_layer.visible,
            xs.canvas.qt_viewer.isVisible(),
            xs._scale_bar.visible,
            xs.widget.plot.isVisible(),
        ),
        "slider": xs.slider.value(),
        "label": xs.label_widget.text(),
        "cursor": list(xs._cursor.get_xdata()),
    }


def test_asynchronous_cross_sections_show_one_first_draw_per_turn(env, qtbot, turn_counter):
    """Issue 23: the panel's parts each land on an event-loop turn of their own (a first
    draw each: the canvas's GL context, the lumen contour, the scale bar's glyphs, the
    marker in the main view), each hidden until its turn; the end is what a synchronous
    call shows."""
    s0 = 0.3 * env.curve.length
    kw = dict(size=14.0, pixel_size=0.4, labels_layer="lumen labels", position=s0)
    ref = vessel.add_cross_sections(env.viewer, "axis", "vol", **kw)
    qtbot.waitUntil(ref.canvas.qt_viewer.isVisible)  # the dock shows on the next turns
    assert ref.widget.plot.wait()
    expected = _on_screen(ref)
    ref.close()
    seen = []
    xs = vessel.add_cross_sections(env.viewer, "axis", "vol", asynchronous=True, **kw)
    cls = type(xs)

    def record(name, after=None):
        real = getattr(cls, name)

        def spy(self, *args, **kwargs):
            out = real(self, *args, **kwargs)
            if self is xs:
                seen.append((name, turn_counter["n"]))
                if after is not None:
                    after()
            return out

        qtbot_patch.setattr(cls, name, spy)

    def shown(what, event):  # a part made visible: its first draw comes on this turn
        if getattr(event, "value", event):  # a napari event, or psygnal's value
            seen.append((what, turn_counter["n"]))

    def watch_panel():
        xs._scale_bar.events.visible.connect(lambda e: shown("scale bar", e))
        qv, real_show = xs.canvas.qt_viewer, xs.canvas.qt_viewer.show
        qv.show = lambda: (seen.append(("canvas", turn_counter["n"])), real_show())

    def at_dock():  # docked with its GL canvas and the new layers still hidden
        assert not xs.canvas.qt_viewer.isVisible() and not xs._scale_bar.visible
        assert not xs.lumen_layer.visible and not xs.marker_layer.visible
        assert xs.widget.plot.held and not xs.ready

    qtbot_patch = pytest.MonkeyPatch()
    try:
        record("_make_panel", watch_panel)
        record("_add_section_image")
        record("_add_lumen", lambda: xs.lumen_layer.events.visible.connect(
            lambda e: shown("lumen shown", e)))  # fmt: skip
        record("_add_marker", lambda: xs.marker_layer.events.visible.connect(
            lambda e: shown("marker shown", e)))  # fmt: skip
        record("_dock", at_dock)
        record("_go_live")
        assert xs.wait(120) and xs.ready
    finally:
        qtbot_patch.undo()
    names = [name for name, _ in seen]
    assert names == ["_make_panel", "_add_section_image", "_add_lumen", "_add_marker", "_dock",
                     "marker shown", "canvas", "lumen shown", "scale bar", "_go_live"]  # fmt: skip
    turns = [n for _, n in seen]
    assert all(b > a for a, b in itertools.pairwise(turns)), seen
    assert xs.widget.plot.wait()
    got = _on_screen(xs)
    for key, value in expected.items():
        np.testing.assert_equal(got[key], value, err_msg=key)
    xs.close()


def test_the_lumen_plot_is_drawn_in_a_worker_as_matplotlib_draws_it(env, qtbot, monkeypatch):
    """The plot's image is matplotlib's own Agg draw of the figure at the widget's size,
    made off the UI thread (its first draw and after a resize); its cursor is at ``s``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from napari_curved_sections.plugin._qt.section_panel import ProfileFigure

    threads = threads_of_calls(monkeypatch, ProfileFigure, "render")
    xs = vessel.add_cross_sections(
        env.viewer, "axis", "vol", size=14.0, pixel_size=0.4, labels_layer="lumen labels",
        asynchronous=True,
    )  # fmt: skip
    assert xs.wait(120)
    plot = xs.widget.plot
    for width, height in ((plot.width(), plot.height()), (plot.width() - 40, 190)):
        plot.setFixedSize(width, height)
        qtbot.waitUntil(lambda w=width, h=height: plot.rendered.size == (w, h), timeout=30000)
        assert plot.wait()
        p = lumen_profile(env.curve, env.labels, 1, step=1.6, size=14.0, scale=SCALE)
        ref = ProfileFigure.of(p)
        ref.figure.set_size_inches(width / 100, height / 100)
        canvas = FigureCanvasAgg(ref.figure)
        canvas.draw()
        # the same picture; constrained layout, solved from the sizes drawn before, may
        # place a label's antialiased edge a fraction of a pixel apart
        got, want = plot.rendered.rgba.astype(int), np.asarray(canvas.buffer_rgba()).astype(int)
        assert got.shape == want.shape == (height, width, 4)
        assert np.abs(got - want).max() <= 16 and np.mean(got != want) < 0.01
        x0, x1 = ref.cursor.axes.transData.transform([[0.0, 0.0], [1.0, 0.0]])[:, 0]
        np.testing.assert_allclose(plot.rendered.x_of_s, (x0, x1 - x0))
    # a new profile (a curve edit) is plotted in the worker too
    p2 = {key: np.asarray(v) * (2.0 if key == "area" else 1.0) for key, v in p.items()}
    xs.widget.show_profile(p2)
    assert plot.busy and plot.wait()
    ref = ProfileFigure.of(p2)
    ref.figure.set_size_inches(width / 100, height / 100)
    canvas = FigureCanvasAgg(ref.figure)
    canvas.draw()
    got, want = plot.rendered.rgba.astype(int), np.asarray(canvas.buffer_rgba()).astype(int)
    assert np.abs(got - want).max() <= 16 and np.mean(got != want) < 0.01
    np.testing.assert_allclose(plot.plot.lines["area"].get_ydata(), p2["area"])
    assert threads and all(t is not threading.main_thread() for t in threads)
    xs.step(+3)
    assert list(xs._cursor.get_xdata()) == [xs.s, xs.s]
    xs.close()


def test_a_curve_edit_recomputes_the_profile_and_section_in_the_worker(env, monkeypatch):
    """A control point moved with the panel open: the lumen profile, the section and its
    lumen are computed off the UI thread and end as a fresh computation on the edited curve;
    edits faster than they are computed: only the latest curve's result lands."""
    xs = vessel.add_cross_sections(
        env.viewer, "axis", "vol", size=14.0, pixel_size=0.4, labels_layer="lumen labels"
    )
    s = 0.5 * env.curve.length
    xs.set_position(s)
    threads = threads_of_calls(monkeypatch, vessel, "lumen_profile")
    threads += threads_of_calls(monkeypatch, vessel, "cross_section")
    edited = AXIS.copy()
    edited[2] += (1.5, -1.0, 0.5)
    env.cl.data = edited
    assert xs.busy and xs.wait()
    assert threads and all(t is not threading.main_thread() for t in threads)

    def check(points, s):
        curve = MarkerCurve(points)
        p = lumen_profile(curve, env.labels, 1, step=1.6, size=14.0, scale=SCALE)
        for key in ("s", "area", "d_min", "d_max"):
            np.testing.assert_allclose(xs.profile[key], p[key])
        assert xs.widget.plot.wait()
        np.testing.assert_allclose(xs.widget.plot.plot.lines["area"].get_ydata(), p["area"])
        ref = cross_section(curve, env.image, s, size=14.0, pixel_size=0.4, scale=SCALE)
        np.testing.assert_allclose(xs.layer.data, ref.data)
        np.testing.assert_allclose(xs.layer.translate, ref.origin)
        np.testing.assert_allclose(xs.marker_layer.data[0], ref.point, atol=1e-9)
        lumen = cross_section(curve, env.labels == 1, s, size=14.0, pixel_size=0.4,
                              scale=SCALE)  # fmt: skip
        np.testing.assert_array_equal(xs.lumen_layer.data, lumen.data >= 0.5)
        assert xs.s == pytest.approx(s) and xs.curve.length == pytest.approx(curve.length)

    check(edited, s)
    # a drag: 8 edits with no event processed between, the last one shortens the curve
    shown = []
    original = xs.widget.show_profile
    xs.widget.show_profile = lambda p: (shown.append(p), original(p))
    for k in range(8):
        points = AXIS.copy()
        points[2, 2] += 0.5 * k
        env.cl.data = points
    short = AXIS[:2]
    env.cl.data = short
    assert xs.wait()
    assert 1 <= len(shown) < 9
    check(short, min(s, MarkerCurve(short).length))
    assert all(t is not threading.main_thread() for t in threads)
    xs.close()


def test_cross_sections_closed_while_their_turns_run_leave_nothing(env, qtbot):
    """Closed after the marker is in but before the panel is live: the marker, the dock
    and the canvas go, and nothing comes later."""
    viewer = env.viewer
    n_layers, n_docks = len(viewer.layers), len(viewer.window.dock_widgets)
    xs = vessel.add_cross_sections(
        viewer, "axis", "vol", size=14.0, pixel_size=0.4, labels_layer="lumen labels",
        asynchronous=True,
    )  # fmt: skip
    qtbot.waitUntil(lambda: getattr(xs, "marker_layer", None) is not None, timeout=120000)
    assert not xs.ready
    xs.close()
    assert len(viewer.layers) == n_layers and len(viewer.window.dock_widgets) == n_docks
    qtbot.wait(1000)  # the turns left are cancelled: nothing docks or goes live
    assert len(viewer.layers) == n_layers and len(viewer.window.dock_widgets) == n_docks
    assert not xs.ready and not xs.busy and xs.canvas.qt_viewer is None


def test_centerline_layer_is_an_editable_marker_curve(env):
    layer = vessel.centerline_from_labels_layer(env.viewer, "lumen labels", 1)
    assert role_of(layer) == "marker_curve"
    pts = MarkerCurve(layer.data)(np.linspace(0, 1, 500))
    d, _ = cKDTree(env.curve(np.linspace(0, 1, 5000))).query(pts)
    assert d.max() <= SCALE.max() * 1.5


def test_asynchronous_centerline_is_computed_in_a_worker_thread(env, monkeypatch):
    import threading

    threads = threads_of_calls(monkeypatch, vessel, "centerline_from_labels")
    n = len(env.viewer.layers)
    job = vessel.centerline_from_labels_layer(env.viewer, "lumen labels", 1, asynchronous=True)
    assert isinstance(job, vessel.CenterlineJob)
    layer = job.wait()
    assert threads and threads[0] is not threading.main_thread()
    assert len(env.viewer.layers) == n + 2  # the curve and its spline display
    assert role_of(layer) == "marker_curve" and not job.busy
    pts = MarkerCurve(layer.data)(np.linspace(0, 1, 500))
    d, _ = cKDTree(env.curve(np.linspace(0, 1, 5000))).query(pts)
    assert d.max() <= SCALE.max() * 1.5


def test_bad_layers_are_refused_before_anything_is_added(env):
    n = len(env.viewer.layers)
    with pytest.raises(ValueError, match="pick a Labels layer"):
        vessel.add_cross_sections(env.viewer, "axis", "vol", labels_layer="vol")
    with pytest.raises(ValueError, match="Points layer"):
        vessel.add_straightened_cpr(env.viewer, "vol", "vol")
    with pytest.raises(ValueError, match="label 5 does not occur"):
        vessel.centerline_from_labels_layer(env.viewer, "lumen labels", 5)
    assert len(env.viewer.layers) == n
