"""Every figure is drawn from a tiny study (netCDF files only), is not blank, has labelled axes with units,
and names the grain sizes it had to leave out."""

from __future__ import annotations

import pytest
from matplotlib.image import imread

from dustsph.analysis.reduce import read_netcdf
from dustsph.plots import figures as F
from dustsph.plots.style import output_paths

MIN_PIXEL_VARIANCE = 1e-3  # grey-level variance of the PNG (a blank figure has 0)

# figure -> substrings that the axis / colour-bar labels must contain (units)
LABELS = {
    "1": ["x [au]", "y [au]", "g cm$^{-3}$"],
    "2": ["x [au]", "z [au]", "g cm$^{-3}$"],
    "3": ["R [au]", "z [au]", "g cm$^{-3}$"],
    "4": ["R [au]", r"\rho_{\rm dust} / \rho_{\rm gas}", r"\Sigma_{\rm dust} / \Sigma_{\rm gas}"],
    "5": ["z [au]", "g cm$^{-3}$", "[yr]"],
    "6": ["R [au]", "z [au]", "m s$^{-1}$"],
    "7": ["grain size s [cm]", "m s$^{-1}$"],
}


@pytest.fixture(scope="module")
def study(tiny_study):
    return [read_netcdf(p) for p in tiny_study.values()]


def _labels(fig):
    out = []
    for ax in fig.axes:
        out += [ax.get_xlabel(), ax.get_ylabel()]
    return out


def _texts(fig):
    return [t.get_text() for t in fig.texts] + [t.get_text() for ax in fig.axes for t in ax.texts]


@pytest.mark.parametrize("key", list(F.FIGURES))
def test_figure_drawn_labelled_not_blank(key, study, tmp_path):
    name, func = F.FIGURES[key]
    fig = func(study, tmp_path / name)
    try:
        png, pdf = output_paths(tmp_path / name)
        assert png.is_file() and pdf.is_file() and pdf.stat().st_size > 1000
        assert pdf.read_bytes().startswith(b"%PDF")
        img = imread(png)
        grey = img[..., :3].mean(axis=-1)
        assert grey.var() > MIN_PIXEL_VARIANCE, "figure looks blank"
        labels = _labels(fig)
        visible = [ax for ax in fig.axes if ax.axison]
        assert all(ax.get_xlabel() or ax.get_ylabel() for ax in visible), labels
        for needed in LABELS[key]:
            assert any(needed in lab for lab in labels), (needed, labels)
        texts = " ".join(_texts(fig))
        assert "H/R = 0.05" in texts  # every figure states the disc's aspect ratio
        if key in ("1", "2", "4", "7"):  # the low-resolution study has 8 sizes; the tiny one only 4
            assert "left out" in texts and "1 μm" in texts and "10 m" in texts
        else:
            assert "left out" not in texts
        if key == "6":  # the output closest to 400 yr after injection, for both rows and both columns
            titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
            assert len(titles) == 4 and all("400 yr after injection" in t for t in titles)
    finally:
        fig.clear()


def test_missing_sizes_are_noted_not_faked(study, tmp_path):
    only_10cm = [d for d in study if d.attrs["grain_label"] == "10cm"]
    fig = F.fig5_vertical_profiles(only_10cm, tmp_path / "f5")
    texts = " ".join(_texts(fig))
    assert "100 μm" in texts and "not in this study" in texts
    assert not fig.axes[0].lines  # no curve drawn
    fig.clear()
    fig = F.fig6_vz_contours(only_10cm, tmp_path / "f6")
    texts = " ".join(_texts(fig))
    assert "1 mm" in texts and "100 μm" in texts and "left out" in texts
    assert all(not ax.collections for ax in fig.axes)
    fig.clear()


def test_figure_selection_and_draw_all(study, tmp_path):
    assert F.parse_figure_list("all") == list(F.FIGURES)
    assert F.parse_figure_list("1, fig3,fig5_vertical_profiles") == ["1", "3", "5"]
    with pytest.raises(ValueError, match="allowed"):
        F.parse_figure_list("8")
    written = F.draw_figures({d.attrs["grain_label"]: d for d in study}, tmp_path, "5")
    assert [p.name for p in written] == ["fig5_vertical_profiles.png", "fig5_vertical_profiles.pdf"]
    assert all(p.is_file() for p in written)
