"""A book slider in a live kernel recomputes its frame at a value between the precomputed ones.

The reader's move is sent as a front end sends it: a ``comm_msg`` "update" of the slider
model's ``index`` over the kernel's shell channel (what JupyterLab does when the handle is
dragged), not a Python-side assignment.  The static side (frames switched by ``jslink`` with
no kernel) is tested in the browser, tests/test_book_browser.py.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

jupyter_client = pytest.importorskip("jupyter_client")

SETUP = """
import json, matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from saf_core.book.widgets import frame_slider

calls = []
def draw(q):
    calls.append(q)
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1], [0, q])
    ax.set_title(f"q = {q:g}", fontsize=10)
    return fig

box = frame_slider([1.0, 2.0, 3.0], draw, description="q", fmt="{:.2f}", initial=0)
slider, stack, *_ = box.children
frames = [image.value for image in stack.children]
print(json.dumps({"model_id": slider.model_id, "calls": len(calls)}))
"""

REPORT = """
shown = box.children[1]
print(json.dumps({
    "live": shown is not stack,
    "label": slider.label,
    "drawn": calls[-1],
    "fresh": shown.value not in frames,
    "same_as_direct_draw": shown.value == box.frame_layout.png(draw(calls[-1])),
}))
"""


def _run(kc, code: str) -> dict:
    reply = kc.execute_interactive(code, timeout=120, output_hook=_collect(out := []))
    assert reply["content"]["status"] == "ok", reply["content"]
    return json.loads("".join(out).strip().splitlines()[-1])


def _collect(out: list):
    def hook(msg):
        if msg["msg_type"] == "stream":
            out.append(msg["content"]["text"])
        elif msg["msg_type"] == "error":
            raise AssertionError("\n".join(msg["content"]["traceback"]))
    return hook


def _move(kc, model_id: str, index: int) -> None:
    """Send the front end's "slider moved" message to the kernel."""
    msg = kc.session.msg("comm_msg", {"comm_id": model_id, "data": {
        "method": "update", "state": {"index": index}, "buffer_paths": []}})
    kc.shell_channel.send(msg)


def test_live_slider_recomputes_a_frame_between_precomputed_ones():
    km, kc = jupyter_client.manager.start_new_kernel(kernel_name="python3",
                                                       cwd=str(Path(__file__).parents[1]))
    try:
        setup = _run(kc, SETUP)
        assert setup["calls"] == 3  # the three static frames, drawn in advance
        _move(kc, setup["model_id"], 1)  # the first move: the kernel learns it is live
        first = _run(kc, REPORT)
        assert first["live"] and first["label"] == "2.00" and first["drawn"] == 2.0
        between = _run(kc, 'print(json.dumps({"k": [l for l, _ in slider.options].index("1.50")}))')
        _move(kc, setup["model_id"], between["k"])
        moved = _run(kc, REPORT)
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
    assert moved["label"] == "1.50" and moved["drawn"] == 1.5
    assert moved["fresh"] and moved["same_as_direct_draw"]
