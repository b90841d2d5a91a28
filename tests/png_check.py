"""A PNG written by a plot: it exists, decodes, and is not blank."""

from pathlib import Path

from matplotlib.image import imread


def assert_plot_png(path, min_colour_fraction=1e-3):
    """Decodes ``path`` with matplotlib; asserts the pixels vary and that some are coloured (a curve
    drawn in one of matplotlib's colours, not only black axes on white). Returns the pixels."""
    path = Path(path)
    assert path.is_file(), f"{path} was not written"
    pixels = imread(path)[..., :3]
    assert pixels.ndim == 3 and min(pixels.shape[:2]) > 100, f"{path}: {pixels.shape}"
    assert pixels.std() > 0.02, f"{path} is blank (pixel standard deviation {pixels.std():.4f})"
    coloured = (pixels.max(axis=2) - pixels.min(axis=2)) > 0.25
    assert coloured.mean() > min_colour_fraction, f"{path} has no coloured curve ({coloured.mean():.2e} of its pixels)"
    return pixels
