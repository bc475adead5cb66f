import matplotlib
import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.reachability.plot import ellipse_points, plot_shell, projection, section
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

matplotlib.use("Agg")


def _shell():
    rot = np.array([[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]])
    return DualEllipsoidShell(
        Ellipsoid.from_axes([0.1, 0.0, 0.2], [0.6, 0.5, 0.4], rot),
        Ellipsoid.sphere([0.15, 0.0, 0.1], 0.2),
        0.5,
        robot="test",
    )


def test_plot_writes_png(tmp_path):
    shell = _shell()
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.7, 0.8, size=(3000, 3))
    mu = shell.soft_membership(pts, 5.0)
    path = tmp_path / "shell.png"
    fig = plot_shell(pts, mu, shell, path=path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    axes = fig.axes[:3]
    assert [a.get_xlabel() for a in axes] == ["x [m]", "x [m]", "y [m]"]
    for a in axes:
        assert len(a.lines) == 4  # outer and inner: section and silhouette
        assert len(a.collections) == 1


def test_plot_on_given_axes_and_errors():
    from matplotlib.figure import Figure

    shell = _shell().outer_only()
    pts = np.zeros((10, 3))
    fig = Figure()
    axes = fig.subplots(1, 3)
    assert plot_shell(pts, np.ones(10), shell, ax=axes) is fig
    assert all(len(a.lines) == 2 for a in axes)
    with pytest.raises(AnchorValueError, match="three"):
        plot_shell(pts, np.ones(10), shell, ax=axes[:2])
    with pytest.raises(AnchorValueError, match="mu"):
        plot_shell(pts, np.ones(9), shell)
    with pytest.raises(AnchorValueError, match="mu"):
        plot_shell(pts, np.full(10, 2.0), shell)
    with pytest.raises(AnchorValueError, match="cannot write"):
        plot_shell(pts, np.ones(10), shell, path="/nonexistent-dir/shell.png")
    with pytest.raises(AnchorValueError, match="cannot write"):
        plot_shell(pts, np.ones(10), shell, path="/tmp/shell.unknown_format")


def test_section_and_projection_of_known_ellipsoid():
    ell = Ellipsoid.from_axes([1.0, 2.0, 3.0], [0.5, 1.0, 2.0])
    centre, m = section(ell, (0, 1), 2, 3.0 + 2.0 * np.sqrt(0.75))  # z = c + 2 sqrt(3/4)
    np.testing.assert_allclose(centre, [1.0, 2.0])
    np.testing.assert_allclose(1 / np.sqrt(np.diag(m)), [0.25, 0.5])  # half-size at that height
    assert section(ell, (0, 1), 2, 5.01) is None
    centre, m = projection(ell, (1, 2))
    np.testing.assert_allclose(m, np.diag([1.0, 0.25]))
    pts = ellipse_points(centre, m)
    d = np.einsum("ij,jk,ik->i", pts - centre, m, pts - centre)
    np.testing.assert_allclose(d, 1.0)
    # a tilted ellipsoid: every point of the 3-D section lies on the ellipsoid surface
    rot = np.array([[0.8, 0.0, -0.6], [0.0, 1.0, 0.0], [0.6, 0.0, 0.8]])
    tilted = Ellipsoid.from_axes([0.0, 0.0, 0.0], [0.3, 0.5, 0.9], rot)
    c2, m2 = section(tilted, (0, 1), 2, 0.2)
    ring = ellipse_points(c2, m2)
    ring3 = np.column_stack([ring, np.full(len(ring), 0.2)])
    np.testing.assert_allclose(tilted.distance(ring3), 1.0, atol=1e-9)
