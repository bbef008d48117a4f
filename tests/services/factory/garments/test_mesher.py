import numpy as np
import pytest
from scipy.spatial import cKDTree

from api_schemas.garments import Category, GarmentType
from services.factory.garments.mesher import mesh_pattern, pack_uv, resample
from services.factory.garments.pattern import bottom_pattern, top_pattern
from services.factory.garments.template import SPACING
from services.pipeline.template import load_template

DRAFT = {Category.top: top_pattern, Category.bottom: bottom_pattern}


@pytest.fixture(scope="module", params=list(GarmentType), ids=lambda g: g.value)
def rebuilt(request):
    garment = request.param
    template = load_template(garment)
    pattern = DRAFT[garment.category](garment, template.meta["measurements"])
    return template, mesh_pattern(pattern, SPACING[garment.category])


def test_resample_keeps_ends_and_spacing():
    line = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    pts = resample(line, 5)
    assert np.allclose(pts[[0, -1]], line[[0, -1]])
    assert np.allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), 0.5)


def exact(template, mesh) -> bool:
    """Whether the rebuilt mesh is the committed one, vertex for vertex. Triangle's quality
    refinement turns near-degenerate choices on last-bit differences of its input, and numpy's
    maths take other SIMD paths on other CPUs: on one with AVX2 and no AVX-512 the tops' panels
    mesh with 4 to 8 vertices fewer or more inside than committed, their outlines alike."""
    return len(mesh.points) == len(template.pattern) and np.array_equal(mesh.faces, template.faces)


def boundary_in_template(template, mesh) -> tuple[np.ndarray, np.ndarray]:
    """The rebuilt mesh's outline vertices ``(k,)`` and the committed vertex of the same panel
    at each ``(k,)`` (front and back panels lie on each other in the pattern plane)."""
    ours = np.unique(np.concatenate(list(mesh.edge_vertices.values())))
    theirs = np.empty_like(ours)
    for i in np.unique(mesh.vertex_panel[ours]):
        sel = mesh.vertex_panel[ours] == i
        candidates = np.flatnonzero(template.vertex_panel == i)
        distance, k = cKDTree(template.pattern[candidates]).query(mesh.points[ours[sel]])
        assert distance.max() < 1e-6  # the outline is resampled alike on every machine
        theirs[sel] = candidates[k]
    return ours, theirs


def area(points, faces) -> float:
    p = points[faces]
    a, b = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return float(0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum())


def test_meshing_reproduces_the_committed_topology(rebuilt):
    template, mesh = rebuilt
    if exact(template, mesh):
        assert np.allclose(mesh.points, template.pattern, atol=1e-6)
        assert np.array_equal(mesh.seam_pairs, template.seam_pairs)
        return
    boundary_in_template(template, mesh)
    assert abs(len(mesh.points) - len(template.pattern)) <= 0.01 * len(template.pattern)
    assert abs(area(mesh.points, mesh.faces) - area(template.pattern.astype(np.float64), template.faces)) < 1e-6
    assert len(mesh.seam_pairs) == len(template.seam_pairs)


def test_seam_edges_pair_one_to_one(rebuilt):
    _, mesh = rebuilt
    for seam in mesh.pattern.seams:
        a, b = mesh.edge_vertices[seam.a], mesh.edge_vertices[seam.b]
        assert len(a) == len(b), seam
        # opposite directions: the start of one edge meets the end of the other
        la = np.linalg.norm(np.diff(mesh.points[a], axis=0), axis=1).sum()
        lb = np.linalg.norm(np.diff(mesh.points[b], axis=0), axis=1).sum()
        assert abs(la - lb) / max(la, lb) < 0.1, (seam, la, lb)


def test_faces_are_counter_clockwise_in_the_pattern(rebuilt):
    _, mesh = rebuilt
    p = mesh.points[mesh.faces]
    a, b = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    assert (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] > 0).all()


def test_pack_uv_keeps_one_scale_and_disjoint_boxes(rebuilt):
    template, mesh = rebuilt
    uv, boxes = pack_uv(mesh)
    if exact(template, mesh):
        assert np.allclose(uv, template.uv, atol=1e-6)
    else:  # the panels' boxes come from their outlines, which every machine meshes alike
        ours, theirs = boundary_in_template(template, mesh)
        assert np.allclose(uv[ours], template.uv[theirs], atol=1e-6)
    scales = []
    for i in range(len(boxes)):
        sel = mesh.vertex_panel == i
        scales.append(np.ptp(uv[sel, 0]) / np.ptp(mesh.points[sel, 0]))
    assert np.allclose(scales, scales[0])
    names = list(boxes)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            a, b = boxes[names[i]], boxes[names[j]]
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], (names[i], names[j])


def test_mirrored_and_symmetric_panels_mesh_as_mirror_images(rebuilt):
    _, mesh = rebuilt
    names = [p.name for p in mesh.pattern.panels]
    for pid, panel in enumerate(mesh.pattern.panels):
        mine = mesh.points[mesh.vertex_panel == pid]
        if panel.symmetric:
            other = mine
        elif panel.mirror_of is not None:
            other = mesh.points[mesh.vertex_panel == names.index(panel.mirror_of)]
        else:
            continue
        distance, _ = cKDTree(other).query(mine * [-1, 1])
        assert len(mine) == len(other) and distance.max() < 1e-9, panel.name
    edges = np.sort(np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]]), 1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert uses.max() == 2  # a manifold surface with boundary
