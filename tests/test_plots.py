"""her_lab.plots.save_figure: pictures stored small that look as matplotlib drew them."""

import io

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from her_lab.plots import save_figure


def _busy_figure() -> Figure:
    """A dozen coloured lines over translucent bands, like a sweep's plots."""
    fig = Figure(figsize=(7.2, 4.2), dpi=100)
    ax = fig.subplots()
    x = np.linspace(0.0, 1.0, 300)
    for i in range(12):
        ax.fill_between(x, i / 12 - 0.04, i / 12 + 0.04, color=f"C{i % 10}", alpha=0.2, lw=0)
        ax.plot(x, i / 12 + 0.03 * np.sin(20 * x + i), color=f"C{i % 10}", lw=1.4, label=f"variant {i}")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def test_a_png_is_stored_with_a_palette_a_fraction_of_the_size_and_the_same_look(tmp_path):
    fig = _busy_figure()
    drawn = io.BytesIO()
    fig.savefig(drawn, format="png")
    save_figure(fig, tmp_path / "curve.png")

    saved = Image.open(tmp_path / "curve.png")
    assert saved.mode == "P"
    assert (tmp_path / "curve.png").stat().st_size < 0.6 * len(drawn.getvalue())
    a = np.asarray(Image.open(drawn).convert("RGB"), dtype=float)
    b = np.asarray(saved.convert("RGB"), dtype=float)
    assert a.shape == b.shape
    assert np.abs(a - b).mean() < 1.0, "on average within one level of 255 per colour channel"
    assert np.mean(np.abs(a - b).max(axis=2) > 24) < 0.005, "hardly any pixel visibly off"
    assert not list(tmp_path.glob("*.tmp")), "written atomically"


def test_other_formats_are_saved_as_matplotlib_writes_them(tmp_path):
    save_figure(_busy_figure(), tmp_path / "curve.svg")
    assert (tmp_path / "curve.svg").read_text().lstrip().startswith("<?xml")
