"""3D phantoms from surface models: a tube tree of known centrelines and radii (tests/mesh_geometry.py)
as STL (closed and with an open inlet), OBJ and VTP; the phantom it makes loads and trains like rca3d."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("trimesh")

from mesh_geometry import write_tree_mesh  # noqa: E402

from gwtool.phantom import Phantom, import_image  # noqa: E402
from gwtool.phantom.mesh_import import mesh_tube_tree  # noqa: E402


@pytest.fixture(scope="module")
def stl(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "tree.stl"
    return path, write_tree_mesh(path)


def _check_tree(tt, truth) -> None:
    assert len(tt.names) == 3 and tt.parents == [None, 0, 0]
    order = ["main", "a", "b"]
    for k, (pts, rad) in enumerate(zip(tt.points_mm, tt.radii_mm)):
        tp, tr = truth[order[k] if k == 0 else min(("a", "b"), key=lambda n: np.linalg.norm(truth[n][0][-1] - pts[-1]))]
        d = np.linalg.norm(pts[:, None] - tp[None, ::5], axis=2)
        near = d.argmin(axis=1)
        inner = (near > 8) & (near < len(tp[::5]) - 8)  # 4 mm away from the ends and the junction
        assert d.min(axis=1).max() < 2.0 * float(tr.max())  # every point lies inside the true tube
        assert np.median(d.min(axis=1)[inner]) < 0.3  # centred to a fraction of a voxel
        err = rad[inner] - tr[::5][near[inner]]
        assert abs(np.median(err)) < 0.25 and np.abs(err).max() < 0.6, (k, np.median(err), np.abs(err).max())
        length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
        true_len = np.linalg.norm(np.diff(tp, axis=0), axis=1).sum()
        assert abs(length - true_len) < 2.0 * float(tr.max()) + 1.0, (k, length, true_len)
    assert np.linalg.norm(tt.points_mm[0][0] - truth["main"][0][0]) < 2.5  # the ostium: the widest end


def test_centrelines_and_radii_of_a_known_tube_tree(stl):
    path, truth = stl
    _check_tree(mesh_tube_tree(path), truth)


def _write_vtp(path, mesh) -> None:
    """VTK XML PolyData of a trimesh, written by vtk's own writer (the format ParaView and vmtk save)."""
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(mesh.vertices, dtype=np.float64), deep=True))
    faces = np.asarray(mesh.faces, dtype=np.int64)
    cells = vtk.vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.arange(0, 3 * len(faces) + 1, 3, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(faces.ravel(), deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(pts)
    poly.SetPolys(cells)
    w = vtk.vtkXMLPolyDataWriter()
    w.SetFileName(str(path))
    w.SetInputData(poly)
    assert w.Write() == 1


@pytest.mark.parametrize("suffix,open_end", [(".stl", True), (".obj", False), (".vtk", False), (".vtp", False)])
def test_open_inlet_and_other_formats(tmp_path, stl, suffix, open_end):
    path = tmp_path / f"tree{suffix}"
    if suffix in (".vtk", ".vtp"):  # legacy VTK through meshio, VTK XML PolyData through vtk
        import meshio
        import trimesh

        m = trimesh.load(stl[0], force="mesh")
        if suffix == ".vtk":
            meshio.write(path, meshio.Mesh(m.vertices, [("triangle", m.faces)]))
        else:
            _write_vtp(path, m)
        truth = stl[1]
    else:
        truth = write_tree_mesh(path, open_end=open_end)
    tt = mesh_tube_tree(path)
    _check_tree(tt, truth)
    assert any("capped" in n for n in tt.notes) == open_end


def test_unreadable_vtp_is_one_line_naming_the_file(tmp_path):
    pytest.importorskip("vtk")
    from gwtool.errors import GwtoolError

    bad = tmp_path / "broken.vtp"
    bad.write_text("<VTKFile type='PolyData'><PolyData><Piece NumberOfPoints='0'")
    with pytest.raises(GwtoolError) as exc:
        mesh_tube_tree(bad)
    assert "broken.vtp" in str(exc.value) and "malformed" in str(exc.value) and "\n" not in str(exc.value)


def test_given_entry_turns_the_tree_around(stl):
    path, truth = stl
    tip = truth["a"][0][-1]
    tt = mesh_tube_tree(path, entry_mm=tip)
    assert np.linalg.norm(tt.points_mm[0][0] - tip) < 2.5
    with pytest.raises(Exception, match="nearest vessel end"):
        mesh_tube_tree(path, entry_mm=truth["main"][0][300])  # mid-vessel, far from any end


@pytest.mark.slow
def test_mesh_phantom_loads_and_the_expert_reaches_its_main_targets(stl, tmp_path):
    from gwtool.env.env import GuidewireEnv
    from gwtool.env.expert import run_expert_episode

    path, truth = stl
    out = tmp_path / "meshph"
    import_image(path, out)
    ph = Phantom.load(str(out))
    assert ph.is_3d and len(ph.tubes_mm) == 3 and ph.camera is not None
    assert ph.mm_per_px == pytest.approx(0.333, abs=0.01)  # rca3d's scale at the tree
    assert ph.project(ph.entry_mm) == pytest.approx(ph.entry_px, abs=2.5)
    assert np.allclose(ph.catheter_path_mm[-1], ph.entry_mm, atol=1e-3)
    env = GuidewireEnv(phantom=str(out), stage=None, targets="prox-main,med-main", seed=0)
    for k, name in enumerate(("prox-main", "med-main")):
        ep = run_expert_episode(env, name, k)
        assert ep.success, (name, ep.info.get("terminal_reason"))
