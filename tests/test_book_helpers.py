"""Unit tests of the book helpers: saf_core.book.records and the static sliders of saf_core.book.widgets."""
from __future__ import annotations

import io
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from saf_core.book.widgets import figure_png, frame_grid, frame_slider  # noqa: E402
from saf_core.plotting import plot_chain_schematic, plot_sdof_runs  # noqa: E402
from saf_core.book.records import (RECORDS_ENV, compare_entry, compare_records, load_records,  # noqa: E402
                              record, records_frame)


@pytest.fixture
def records_file(tmp_path, monkeypatch):
    path = tmp_path / "records" / "nb.json"
    monkeypatch.setenv(RECORDS_ENV, str(path))
    return path


def test_record_writes_plain_json(records_file):
    record("code", "SSU", item="Fig 6", paper="fig6_code_SSU")
    record("amps", np.array([0.5, np.nan, np.float64(2.0)]), kind="rel", tol=1e-9)
    record("frac", [0.25, 0.75], kind="stat", tol=4, stderr=np.array([0.1, 0.1]), n=20)
    record("shown", 3, check=False)
    data = json.loads(records_file.read_text())
    assert data["code"] == {"value": "SSU", "kind": "exact", "item": "Fig 6", "paper": "SSU",
                            "paper_id": "fig6_code_SSU"}
    assert data["amps"]["value"] == [0.5, None, 2.0] and data["amps"]["tol"] == 1e-9
    assert data["frac"]["stderr"] == [0.1, 0.1] and data["frac"]["n"] == 20
    assert data["shown"]["check"] is False
    assert set(load_records(records_file.parent)) == {"nb"}


def test_record_returns_value_without_env(monkeypatch):
    monkeypatch.delenv(RECORDS_ENV, raising=False)
    assert record("x", 1.5, kind="abs", tol=0.1) == 1.5


@pytest.mark.parametrize("kwargs, match", [
    (dict(name="", value=1), "`name`"),
    (dict(name="x", value=1, kind="close"), "`kind`"),
    (dict(name="x", value=1.0, kind="rel"), "`tol`"),
    (dict(name="x", value=1.0, kind="abs", tol=-1), "`tol`"),
    (dict(name="x", value=1.0, kind="abs", tol=float("nan")), "`tol`"),
    (dict(name="x", value=0.5, kind="stat", tol=3), "`stderr`"),
    (dict(name="x", value={"a": 1}), "`value`"),
])
def test_record_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        record(**kwargs)


def test_compare_handles_missing_and_undefined_entries():
    ref = {"value": [1.0, None], "kind": "rel", "tol": 1e-6}
    assert compare_entry({"value": [1.0, None]}, ref) is None
    assert compare_entry({"value": [1.0, 2.0]}, ref) is not None   # NaN pattern differs
    assert compare_entry({"value": [1.0]}, ref) is not None        # shape differs
    assert compare_records({"a": {"value": 1}}, {"a": {"value": 1}, "b": {"value": 2}}) == ["b: not recorded"]


def test_records_frame_compares_with_paper(records_file):
    record("good", 1.6700001, kind="rel", tol=1e-6, item="Fig 10", paper="fig10_q_tilde")
    record("bad", 1.7, kind="rel", tol=1e-6, item="Fig 10", paper="fig10_q_tilde")
    record("unstated", 2.0, kind="rel", tol=1e-6, item="Fig 2")
    record("untagged", 3.0, kind="rel", tol=1e-6)
    frame = records_frame(records_file.parent).set_index("quantity")
    assert frame.loc["good", "agrees"] == "yes" and frame.loc["bad", "agrees"] == "no"
    assert frame.loc["bad", "difference"] == "0.03" and frame.loc["bad", "paper_id"] == "fig10_q_tilde"
    assert frame.loc["unstated", "agrees"] == "" and "untagged" not in frame.index


def _draw(k):
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, k])
    return fig


def test_frame_slider_precomputes_distinct_frames_and_links_in_browser():
    box = frame_slider([1, 2, 3], _draw, description="k", initial=1)
    slider, stack, *_ = box.children
    frames = [child.value for child in stack.children]
    assert len(frames) == 3 and len(set(frames)) == 3 and all(f[:4] == b"\x89PNG" for f in frames)
    assert slider.index == stack.selected_index == 1
    link, _phone_link = box.links
    assert link.source == (slider, "index") and link.target == (stack, "selected_index")
    # jslink's model lives in the browser's widget manager (no kernel round trip)
    assert link.get_state()["_model_name"] == "LinkModel"


def test_frame_grid_links_every_row():
    box = frame_grid([1, 2], [3, 4, 5], lambda a, b: _draw(a * b), descriptions=("a", "b"), initial=(1, 2),
                     phone=False)
    s1, s2, outer = box.children
    assert outer.selected_index == 1 and all(row.selected_index == 2 for row in outer.children)
    *row_links, outer_link = box.links
    assert outer_link.source == (s1, "index") and outer_link.target == (outer, "selected_index")
    assert [link.target[0] for link in row_links] == list(outer.children)
    assert all(link.source == (s2, "index") for link in row_links)


def test_sliders_carry_a_phone_stack_shown_only_on_phones():
    from PIL import Image

    from saf_core.book.figures import PHONE_MAX_VIEWPORT, PHONE_WIDTH_IN
    from saf_core.book.widgets import FRAME_DPI, PHONE_CLASS, WIDE_CLASS

    def wide(k):
        fig, axes = plt.subplots(1, 2, figsize=(7.5, 3))
        for ax in axes:
            ax.plot([0, 1], [0, k])
        return fig

    box = frame_slider([1, 2, 3], wide, initial=1)
    slider, stack, phone_stack, style = box.children
    assert WIDE_CLASS in stack._dom_classes and PHONE_CLASS in phone_stack._dom_classes
    assert f"max-width: {PHONE_MAX_VIEWPORT}px" in style.value and style.layout.display == "none"
    assert stack.selected_index == phone_stack.selected_index == 1
    assert [link.target[0] for link in box.links] == [stack, phone_stack]
    sizes = {Image.open(io.BytesIO(img.value)).size for img in phone_stack.children}
    assert len(sizes) == 1 and sizes.pop()[0] == round(PHONE_WIDTH_IN * FRAME_DPI)  # one size, stacked
    assert box.phone_layout.relaid == 0
    grid = frame_grid([1, 2], [3, 4], lambda a, b: wide(a * b))
    s1, s2, outer, phone_outer, style = grid.children
    assert len(grid.links) == 2 * (2 + 1) and PHONE_CLASS in phone_outer._dom_classes
    s1.index = 1   # live: the precomputed stacks and their style make way for one image
    assert len(grid.children) == 3


def test_frame_grid_goes_live_on_the_first_move_and_draws_any_grid_value():
    drawn = []

    def draw(a, b):
        drawn.append((a, b))
        return _draw(a * b)

    box = frame_grid([1, 2], [3, 4, 5], draw, descriptions=("a", "b"), fmt="{:.2f}")
    s1, s2, outer, *_ = box.children
    assert len(drawn) == 6 and not hasattr(box, "live_values")
    s1.index = 1  # the first move: links dropped, sliders refined, the stack replaced
    assert box.children[2] is not outer and box.live_values == (2.0, 3.0)
    s2.label = "4.50"  # between the precomputed 4 and 5
    assert box.live_values == (2.0, 4.5) and drawn[-1] == (2.0, 4.5)
    assert box.children[2].value not in [img.value for row in outer.children for img in row.children]


def test_static_only_slider_never_redraws():
    drawn = []
    box = frame_slider([1, 2], lambda k: drawn.append(k) or _draw(k), live=False)
    box.children[0].index = 1
    assert drawn == [1, 2] and box.children[1].selected_index == 0  # only the browser link moves it


@pytest.mark.parametrize("call, match", [
    (lambda: frame_slider([], _draw), "`values`"),
    (lambda: frame_slider([1, 2], _draw, initial=2), "`initial`"),
    (lambda: frame_slider([1.0001, 1.0002], _draw, fmt="{:.2f}"), "`fmt`"),
    (lambda: frame_grid([1], [], _draw), "`values1` and `values2`"),
    (lambda: frame_grid([1], [2], _draw, initial=(0, 3)), "`initial`"),
    (lambda: frame_slider([1, 2], _draw, live_values=[1.001, 1.002], fmt="{:.1f}"), "`live_values`"),
    (lambda: plot_chain_schematic(0), "`n`"),
    (lambda: plot_chain_schematic(2.5), "`n`"),
    (lambda: plot_sdof_runs(plt.subplots(1, 3)[1], [], period=0, window=(0, 1)), "`period`"),
    (lambda: plot_sdof_runs(plt.subplots(1, 3)[1], [], period=1, window=(2, 1)), "`window`"),
])
def test_plot_helpers_reject_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_schematic_labels_every_mass():
    fig = plot_chain_schematic(3)
    labels = [t.get_text() for t in fig.axes[0].texts]
    assert {"$m_{1}$", "$m_{2}$", "$m_{3}$"} <= set(labels)
    assert figure_png(fig)[:4] == b"\x89PNG"


def test_sdof_runs_draw_one_envelope_point_per_period_and_only_the_window():
    from types import SimpleNamespace

    t = np.linspace(0.0, 10.0, 1001)  # 100 samples per period 1
    x = (1 + t) * np.cos(2 * np.pi * t)
    run = SimpleNamespace(t=t, x=x[None], v=np.gradient(x, t)[None])
    fig, axes = plt.subplots(1, 3)
    plot_sdof_runs(axes, [run], period=1.0, window=(8.0, 10.0), switch_x=-0.5)
    env_t, env = axes[0].lines[0].get_data()
    assert len(env) == 10 and np.allclose(env_t, np.arange(10))
    assert np.allclose(env, [np.abs(x[k * 100:(k + 1) * 100]).max() for k in range(10)])
    window_t = axes[1].lines[0].get_xdata()
    assert window_t.min() >= 8.0 and window_t.max() == 10.0
    assert axes[2].lines[-1].get_xdata()[0] == -0.5  # the switching line
    with pytest.raises(ValueError, match="two samples per period"):
        plot_sdof_runs(axes, [run], period=0.015, window=(0, 1))
    plt.close("all")


def test_frame_layout_keeps_the_first_layout_and_size_and_the_font_size_key():
    from PIL import Image

    from saf_core.book.figures import FONT_KEY, FrameLayout

    def draw(k):
        fig, (a, b) = plt.subplots(1, 2, figsize=(4, 2))
        a.plot([0, 1], [0, k])
        b.set_title(f"k = {k}", fontsize=10)
        return fig

    layout = FrameLayout(dpi=60)
    frames = [Image.open(io.BytesIO(layout.png(draw(k)))) for k in (1, 2, 3)]
    for f in frames:
        f.load()  # the text chunk follows the image data
    assert {f.size for f in frames} == {(240, 120)} and layout.relaid == 0
    assert {f.info[FONT_KEY] for f in frames} == {f"{10 * 60 / 72:.2f}"}  # 10 pt at 60 dpi
    fig = draw(4)
    layout.png(fig, close=False)
    assert {k: getattr(fig.subplotpars, k) for k in layout.params} == layout.params
    plt.close(fig)


def test_frame_layout_relays_a_frame_whose_labels_would_not_fit():
    from saf_core.book.figures import FrameLayout

    def draw(label):
        fig, (a, b) = plt.subplots(1, 2, figsize=(4, 2))
        b.set_ylabel(label)
        b.set_yticks([0, 1], [label, label])  # wide tick labels into the left panel
        return fig

    layout = FrameLayout(dpi=60)
    layout.png(draw("y"))
    narrow = dict(layout.params)
    layout.png(draw("a much longer label"))
    assert layout.relaid == 1 and layout.params["wspace"] > narrow["wspace"]


def test_drawn_extent_is_what_matplotlib_measures_after_a_draw():
    from saf_core.book.figures import _draw_agg, _drawn_extent

    fig, (a, b) = plt.subplots(1, 2, figsize=(5, 3))
    a.plot([0, 1e-5], [0, 2e6], label="line")
    a.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    a.set(title="title", xlabel="x", ylabel="y")
    b.text(1.2, 0.5, "outside", transform=b.transAxes)
    b.set_title("left", loc="left")
    fig.suptitle("suptitle")
    renderer = _draw_agg(fig, 70).get_renderer()
    for ax in (a, b):
        assert np.allclose(_drawn_extent(ax, renderer).extents, ax.get_tightbbox(renderer).extents)
    plt.close(fig)
