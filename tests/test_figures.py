"""The figure audit every saved figure passes in the tests (models.files.figure_problems): it finds
what a reader would miss, and passes a figure that has it all."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from models.files import figure_problems, save_figure  # noqa: E402


def test_a_bare_figure_is_found_wanting():
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [1, 2, 3])
    ax.plot([0, 1, 2], [3, 2, 1])
    found = figure_problems(fig)
    plt.close(fig)
    assert "no title" in found
    assert any("no x-axis label" in p for p in found) and any("no y-axis label" in p for p in found)
    assert any("2 curves, none labelled" in p for p in found)


def test_labelled_curves_need_a_legend_and_a_complete_figure_passes():
    fig, (a, b) = plt.subplots(2, 1, sharex=True)
    t = np.linspace(0, 1, 10)
    a.plot(t, t, label="one")
    a.plot(t, 2 * t, label="two")
    a.set_ylabel("value [m]")
    b.plot(t, t ** 2)
    b.set_ylabel("square [m^2]")
    b.set_xlabel("time [s]")                      # the shared x axis: labelled once, at the bottom
    fig.suptitle("a figure")
    assert figure_problems(fig) == ["panel 1: 2 labelled curves but no legend"]
    a.legend()
    assert figure_problems(fig) == []
    plt.close(fig)


def test_save_figure_refuses_an_audited_figure_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("ODKIT_FIGURE_AUDIT", "1")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    with pytest.raises(ValueError, match="bare.png: no title"):
        save_figure(fig, tmp_path / "bare.png")
    assert list(tmp_path.iterdir()) == []


def test_an_axis_label_needs_its_unit_unless_the_ticks_are_named():
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [1, 2, 3])
    ax.set_title("t")
    ax.set_xlabel("time")
    ax.set_ylabel("height [m]")
    assert figure_problems(fig) == ["panel 1 ('t'): the x-axis label 'time' gives no unit ([unit], or [-] for none)"]
    ax.set_xticks([0, 1, 2], ["7090", "7825", "7941"])         # station codes: named ticks
    ax.set_xlabel("station")
    assert figure_problems(fig) == []
    plt.close(fig)
