"""Meshes in and pieces out: repair a scan or export into a closed solid, apply a Plan to it with
manifold3d, and read and make 3MF (the bytes: cad.writers writes them).

Lengths are in mm, volumes in mm³. manifold3d is imported only where it is used, so the rest of
the core does not need it."""

import io
import zipfile
from xml.etree import ElementTree
from xml.sax.saxutils import quoteattr

import numpy as np
import trimesh

from .surface import edge_uses, winding_number

# A model whose volume is below this fraction of area^1.5 is a sheet, not a solid (a sphere has
# 0.094, a plate of thickness t and side L about t / (3 L)).
FLAT_VOLUME = 1e-6
# Filling holes is only honest while they are a small part of the surface: beyond this the mesh
# is a surface (a bowl, a terrain patch), and capping it would invent a solid.
MAX_FILLED_AREA = 0.3

REPAIR_HINT = ("repair it first, e.g. in FreeCAD's Mesh workbench (Analyze and repair) or "
               "MeshLab, then load it again")


# ---------------------------------------------------------------------------------------------
# Repair

def repair(mesh):
    """A closed, outward-oriented copy of ``mesh`` and the list of changes made to get it.

    Merges coincident vertices, drops degenerate and duplicate faces, makes the winding
    consistent, closes each hole with triangles on its best-fit plane, orients every body
    outwards (keeping enclosed voids inwards), resolves a surface that passes through itself
    and unites bodies that overlap.

    Raises ValueError with a one-line reason and what to do when that cannot be done honestly:
    non-manifold edges, a non-orientable surface, a flat sheet, holes too big to be holes, a
    self-crossing that does not resolve cleanly."""
    vertices = np.asarray(mesh.vertices, float)
    faces = np.asarray(mesh.faces, np.int64)
    if vertices.size == 0 or len(faces) == 0:
        raise ValueError("the model has no triangles")
    if not np.isfinite(vertices).all():
        raise ValueError("the model has NaN or infinite coordinates; re-export it")
    changes = []
    work = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    count = len(work.vertices)
    work.merge_vertices()
    if len(work.vertices) < count:
        changes.append(f"merged {_n(count - len(work.vertices), 'duplicate vertex')}")
    faces = _drop_bad_faces(work.faces, changes)
    vertices, faces = _split_non_manifold(np.asarray(work.vertices, float), faces, changes)
    _check_not_flat(vertices[np.unique(faces)])

    faces, flipped = _fix_winding(vertices, faces)
    original = len(faces)
    vertices, faces = _fill_holes(vertices, faces, changes)
    faces, flipped = _orient_bodies(vertices, faces, flipped, original)
    if flipped.any():
        changes.append(f"fixed normals ({_n(flipped.sum(), 'face')} reversed)")
    result = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    result.remove_unreferenced_vertices()
    result = _resolve_crossings(result, changes)
    result = _unite_overlaps(result, changes)

    if not (result.is_watertight and result.is_winding_consistent):
        raise ValueError(f"the mesh is still open after repair; {REPAIR_HINT}")
    if result.volume <= FLAT_VOLUME * result.area ** 1.5:
        raise ValueError("the model encloses (almost) no volume: it is a sheet or a double-sided "
                         "surface; give it thickness (e.g. Part > Thickness or Solidify) first")
    return result, changes


def _n(count, noun):
    """'1 hole', '3 holes', '2 duplicate vertices'."""
    count = int(count)
    if count == 1:
        return f"1 {noun}"
    return f"{count} {noun[:-2] + 'ices' if noun.endswith('ex') else noun + 's'}"


def _drop_bad_faces(faces, changes):
    """Faces without repeated vertices, each triangle once. Two copies of a triangle wound
    opposite ways are a zero-thickness wall (a fin, or the wall two touching bodies share): both
    go, which also joins those bodies into one solid."""
    faces = np.asarray(faces, np.int64)
    degenerate = ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
                  | (faces[:, 2] == faces[:, 0]))
    if degenerate.any():
        changes.append(f"removed {_n(degenerate.sum(), 'degenerate face')}")
        faces = faces[~degenerate]
    # A face and its winding: rotate the smallest index first; the rest then ascends or not.
    first = np.argmin(faces, axis=1)
    rolled = faces[np.arange(len(faces))[:, None], (first[:, None] + np.arange(3)) % 3]
    backward = rolled[:, 1] > rolled[:, 2]
    key = np.sort(faces, axis=1)
    _, group, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    group = group.ravel()
    if (counts == 1).all():
        return faces
    keep = np.zeros(len(faces), bool)
    both = (np.bincount(group, weights=backward, minlength=len(counts)) > 0) & \
           (np.bincount(group, weights=~backward, minlength=len(counts)) > 0)
    # the first face of each group, unless the group holds both windings
    firsts = np.unique(group, return_index=True)[1]
    keep[firsts] = ~both[group[firsts]]
    dropped_pairs = int(both.sum())
    duplicates = len(faces) - int(keep.sum()) - 2 * dropped_pairs
    if duplicates:
        changes.append(f"removed {_n(duplicates, 'duplicate face')}")
    if dropped_pairs:
        changes.append(f"removed {_n(dropped_pairs, 'back-to-back face pair')} "
                       "(zero-thickness walls)")
    return faces[keep]


def _split_non_manifold(vertices, faces, changes):
    """(vertices, faces) with every edge shared by more than two triangles split, as slicers
    do: round such an edge, the triangles that bound one wedge of material (the one before it
    faces away from it, the one after it towards) keep the edge between them, each pair its own
    copy; a triangle that bounds no wedge (a fin) is left loose, and loose flat sheets are
    removed. Bodies that touched along the edge become separate bodies. Raises ValueError when
    nothing that encloses a volume is left."""
    unique, counts, row_edge = edge_uses(faces)
    bad = np.flatnonzero(counts > 2)
    if not len(bad):
        return vertices, faces
    # corners (3 f + k: vertex k of face f) of one vertex are joined across the edges a pair of
    # faces keeps; each joined class becomes one vertex
    rows = np.argsort(row_edge, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])
    pairs = [rows[starts[e]:starts[e] + 2] for e in np.flatnonzero(counts == 2)]
    for e in bad:
        pairs += _wedge_pairs(vertices, faces, rows[starts[e]:starts[e + 1]])
    pairs = np.array(pairs, np.int64).reshape(-1, 2)
    links = []
    for side in (0, 1):     # the edge's two ends: in face-edge row 3f + j, corners j and j + 1
        here = pairs[:, 0] // 3 * 3 + (pairs[:, 0] % 3 + side) % 3
        vertex = faces.ravel()[here]
        other = pairs[:, 1] // 3 * 3
        match = np.stack([faces.ravel()[other + k] == vertex for k in range(3)], axis=1)
        links.append(np.column_stack([here, other + np.argmax(match, axis=1)]))
    links = np.concatenate(links)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    n = 3 * len(faces)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    count, label = connected_components(graph, directed=False)
    new_vertices = np.zeros((count, 3))
    new_vertices[label] = vertices[faces.ravel()]
    faces = label.reshape(-1, 3)
    changes.append(f"split {_n(len(bad), 'non-manifold edge')} (triangles of bodies touching "
                   "there, or loose ones, shared it)")
    # loose flat sheets (fins) enclose nothing: drop them
    work = trimesh.Trimesh(new_vertices, faces, process=False, validate=False)
    groups = trimesh.graph.connected_components(work.face_adjacency, nodes=np.arange(len(faces)))
    flat = [g for g in groups if _is_flat(new_vertices[np.unique(faces[g])])]
    if flat:
        keep = np.ones(len(faces), bool)
        keep[np.concatenate(flat)] = False
        faces = faces[keep]
        changes.append(f"removed {_n(len(flat), 'loose flat sheet')} ({_n(int((~keep).sum()), 'face')}"
                       " on non-manifold edges, enclosing no volume)")
    if not len(faces):
        raise ValueError(f"the mesh's faces meet at {_n(len(bad), 'non-manifold edge')} and "
                         f"enclose no volume; {REPAIR_HINT}")
    return new_vertices, faces


def _wedge_pairs(vertices, faces, edge_rows):
    """The pairs of face-edge rows, among the rows of one edge, whose faces bound one wedge of
    material round the edge (sorted by angle; the first faces away from it, the second
    towards)."""
    f = edge_rows // 3
    a = faces[f, edge_rows % 3]
    b = faces[f, (edge_rows % 3 + 1) % 3]
    origin, axis = vertices[a[0]], vertices[b[0]] - vertices[a[0]]
    axis = axis / np.linalg.norm(axis)
    third = vertices[faces[f].sum(axis=1) - a - b] - origin
    across = third - np.outer(third @ axis, axis)
    across /= np.maximum(np.linalg.norm(across, axis=1), 1e-300)[:, None]
    e1 = across[0]
    angle = np.arctan2(across @ np.cross(axis, e1), across @ e1)
    tri = vertices[faces[f]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    opens = np.einsum("ij,ij->i", normal, np.cross(axis, across)) < 0   # material after it
    order = np.argsort(angle, kind="stable")
    found = []
    for i, j in zip(order, np.roll(order, -1)):
        if opens[i] and not opens[j]:
            found.append([edge_rows[i], edge_rows[j]])
    return found


def _is_flat(points):
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return len(points) < 4 or spread[-1] <= 1e-9 * spread[0]


def _check_not_flat(points):
    """Reject a mesh whose vertices all lie in one plane: capping it would give a zero-volume
    double-sided sheet."""
    if _is_flat(points):
        raise ValueError("the model is a flat sheet with no thickness, so it encloses no volume; "
                         "give it thickness (e.g. Part > Extrude or Solidify) before chopping")


def _fix_winding(vertices, faces):
    """Faces wound consistently within each body, and which of them had to be reversed (F,)."""
    work = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    if not work.is_winding_consistent:
        trimesh.repair.fix_winding(work)
        if not work.is_winding_consistent:
            raise ValueError("the surface cannot be oriented (it is one-sided, like a Möbius "
                             f"strip, or self-overlapping); {REPAIR_HINT}")
    fixed = np.asarray(work.faces, np.int64)
    flipped = (fixed != faces).any(axis=1)
    return fixed, flipped


def zip_cracks(vertices, faces):
    """(faces with patches appended — the given ones kept in order —, the boundary loops
    closed) of a manifold mesh whose holes are cracks: thin slivers along edges, as a solid's
    tessellation leaves where two faces' meshes do not share their edge's points. Each loop is
    zipped shut by clipping, again and again, the ear of least area: no new vertex, and the
    patch no wider than the crack (a plane-fitted patch, right for a hole, folds over a sliver)."""
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, np.int64)
    loops = _boundary_loops(faces)
    patches = []
    for loop in loops:
        ring = list(loop)
        while len(ring) > 3:
            ears = np.array([[ring[k - 1], ring[k], ring[(k + 1) % len(ring)]]
                             for k in range(len(ring))])
            k = int(np.argmin(_areas(vertices, ears)))
            patches.append([ring[(k + 1) % len(ring)], ring[k], ring[k - 1]])   # runs it backwards
            del ring[k]
        patches.append(ring[::-1])
    added = np.array(patches, np.int64).reshape(-1, 3)
    return np.vstack([faces, added]), loops


def _fill_holes(vertices, faces, changes):
    """(vertices, faces) with every boundary loop closed; new faces are appended, new vertices
    (fan centres) too."""
    loops = _boundary_loops(faces)
    if not loops:
        return vertices, faces
    new_faces, new_points = [], []
    fans = 0
    for loop in loops:
        triangles, centre = _close_loop(vertices, loop, len(vertices) + len(new_points))
        if centre is not None:
            new_points.append(centre)
            fans += 1
        new_faces.append(triangles)
    added = np.concatenate(new_faces)
    if new_points:
        vertices = np.vstack([vertices, new_points])
    filled = _areas(vertices, added).sum()
    total = filled + _areas(vertices, faces).sum()
    if filled > MAX_FILLED_AREA * total:
        raise ValueError(f"the holes are {filled / total:.0%} of the surface: this is an open "
                         "surface rather than a solid with holes; close or thicken it first")
    note = f"filled {_n(len(loops), 'hole')} (largest {max(map(len, loops))} boundary edges"
    note += f"; {fans} as a fan from the centre)" if fans else ")"
    changes.append(note)
    return vertices, np.vstack([faces, added])


def _areas(vertices, faces):
    t = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def _boundary_loops(faces):
    """Closed loops [vertex indices] of the edges only one face uses, in the direction that face
    runs them (so a patch closing the loop must run it backwards). A vertex where several loops
    meet is split between them, each loop simple."""
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, counts, row = edge_uses(faces)
    outgoing = {}
    for u, v in directed[counts[row] == 1].tolist():
        outgoing.setdefault(u, []).append(v)
    loops = []
    while outgoing:
        start = next(iter(outgoing))
        walk, position = [start], {start: 0}
        while True:
            u = walk[-1]
            if u not in outgoing:
                if len(walk) == 1:
                    break
                raise ValueError(f"the boundary of a hole is not a closed loop; {REPAIR_HINT}")
            v = outgoing[u].pop()
            if not outgoing[u]:
                del outgoing[u]
            if v in position:   # back on the walk: cut off the cycle just closed
                i = position[v]
                loops.append(walk[i:])
                for w in walk[i + 1:]:
                    del position[w]
                del walk[i + 1:]
            else:
                position[v] = len(walk)
                walk.append(v)
    return [np.array(loop) for loop in loops]


def _close_loop(vertices, loop, next_index):
    """(triangles (k, 3), new vertex or None): a patch over one boundary loop, running it
    backwards so that it continues the orientation of the faces around it. Triangulated on the
    loop's best-fit plane when its projection there is a simple polygon, else a fan from the
    loop's centre (new vertex ``next_index``)."""
    ring = loop[::-1]
    if len(ring) == 3:
        return ring[None, :], None
    points = vertices[ring]
    centre = points.mean(axis=0)
    _, _, axes = np.linalg.svd(points - centre)
    flat = (points - centre) @ axes[:2].T
    triangles = _earcut(flat)
    if triangles is not None:
        return ring[triangles], None
    # A fan closes any loop consistently; it is only flat for a star-shaped hole.
    fan = np.column_stack([np.full(len(ring), next_index), ring, np.roll(ring, -1)])
    return fan, centre


def _earcut(flat):
    """(n − 2, 3) indices triangulating the polygon ``flat`` (n, 2), wound like it; None when
    it is not a simple polygon or earcut is not installed."""
    try:
        import mapbox_earcut
        from shapely.geometry import LinearRing
    except ImportError:
        return None
    n = len(flat)
    if not LinearRing(flat).is_simple:
        return None
    triangles = mapbox_earcut.triangulate_float64(
        np.ascontiguousarray(flat, np.float64), np.array([n], np.uint32)).reshape(-1, 3)
    if len(triangles) != n - 2:
        return None
    x, y = flat[:, 0], flat[:, 1]
    polygon = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    a, b, c = (flat[triangles[:, k]] for k in range(3))
    signed = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                    - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    # earcut winds all its triangles one way, whichever way the input runs
    if signed.sum() * polygon < 0:
        triangles, signed = triangles[:, ::-1], -signed
    if abs(np.abs(signed).sum() - abs(polygon)) > 1e-9 * abs(polygon):
        return None
    return triangles


def _orient_bodies(vertices, faces, flipped, original):
    """(faces, reversed (F_original,)): each body wound as most of its input faces were, then
    turned outwards unless it is a void (inside another body, wound inwards)."""
    faces = faces.copy()
    flipped = flipped.copy()
    labels = _body_labels(faces)
    bodies = labels.max() + 1
    # Restore the input's majority winding: fix_winding keeps an arbitrary face's orientation.
    votes = np.bincount(labels[:original], weights=flipped, minlength=bodies)
    sizes = np.bincount(labels[:original], minlength=bodies)
    _reverse(faces, flipped, labels, votes > 0.5 * sizes, original)
    volume = _body_volumes(vertices, faces, labels, bodies)
    inverted = volume < 0
    if inverted.any() and bodies > 1:
        for b in np.flatnonzero(inverted):
            if _enclosing(vertices, faces, labels, b, volume) is not None:
                inverted[b] = False
    _reverse(faces, flipped, labels, inverted, original)
    return faces, flipped


def bodies(mesh):
    """The separate solids of a closed, outward mesh, in order of their first face: each outer
    shell with the voids inside it (a hollow body stays one solid)."""
    labels = _body_labels(mesh.faces)
    count = labels.max() + 1
    if count == 1:
        return [mesh]
    volume = _body_volumes(mesh.vertices, mesh.faces, labels, count)
    owner = np.arange(count)
    for void in np.flatnonzero(volume < 0):
        around = _enclosing(mesh.vertices, mesh.faces, labels, void, volume)
        owner[void] = void if around is None else around
    order = dict.fromkeys(owner[labels])
    return [mesh.submesh([np.isin(labels, np.flatnonzero(owner == b))], append=True)
            for b in order]


def voids_note(mesh, solids):
    """"" or why FreeCAD counts more bodies in this mesh than the ``solids`` it holds (Meshes >
    Split by components counts each connected surface: a void inside a solid is one more)."""
    surfaces = int(_body_labels(mesh.faces).max()) + 1 if len(mesh.faces) else 0
    if surfaces <= solids:
        return ""
    return (f" ({surfaces} connected surfaces, as FreeCAD's Split by components counts them: "
            f"{surfaces - solids} of them enclose voids inside these solids)")


def _reverse(faces, flipped, labels, bodies, original):
    mask = bodies[labels]
    faces[mask] = faces[mask][:, ::-1]
    flipped ^= mask[:original]


def _body_labels(faces):
    """(F,) connected body of each face (through shared edges)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    _, _, row = edge_uses(faces)
    face = np.repeat(np.arange(len(faces)), 3)
    # faces sharing an edge row are connected: link every face to its edges
    size = len(faces) + row.max() + 1
    graph = coo_matrix((np.ones(len(row)), (face, len(faces) + row)), shape=(size, size))
    _, labels = connected_components(graph, directed=False)
    return labels[:len(faces)]


def _body_volumes(vertices, faces, labels, bodies):
    """(bodies,) signed volumes, mm³, about the bounding-box centre (less cancellation)."""
    t = vertices[faces] - 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    v = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])) / 6.0
    return np.bincount(labels, weights=v, minlength=bodies)


def _enclosing(vertices, faces, labels, body, volume):
    """The outward body that inward-wound ``body`` lies inside (it is a void of a hollow
    model), or None."""
    own = np.unique(faces[labels == body])
    probe = vertices[own[np.linspace(0, len(own) - 1, min(8, len(own))).astype(int)]]
    low, high = vertices[own].min(axis=0), vertices[own].max(axis=0)
    for other in np.flatnonzero(volume > 0):
        shell = faces[labels == other]
        box = vertices[np.unique(shell)]
        if (box.min(axis=0) > low).any() or (box.max(axis=0) < high).any():
            continue
        if (winding_number(probe, vertices[shell]) > 0.5).all():
            return other
    return None


def _resolve_crossings(mesh, changes):
    """The mesh with each body whose surface passes through itself (a leg pushed into the body
    it belongs to) replaced by the surface of what it encloses (core.crossings). Crossings
    between separate bodies are _unite_overlaps' (manifold3d's union also takes faces that
    overlap in one plane, which the crossing test does not split)."""
    from . import crossings
    pairs = crossings.crossing_pairs(mesh.vertices, mesh.faces)
    if not len(pairs):
        return mesh
    labels = _body_labels(mesh.faces)
    within = pairs[labels[pairs[:, 0]] == labels[pairs[:, 1]]]
    if not len(within):
        return mesh
    crossed = np.unique(labels[within[:, 0]])
    faces = [mesh.faces[~np.isin(labels, crossed)]]
    vertices = [np.asarray(mesh.vertices)]
    offset = len(mesh.vertices)
    for body in crossed:
        part = mesh.submesh([labels == body], append=True)
        void = part.volume < 0      # wound inwards: resolved as the solid it is the hole of
        try:
            points, triangles, _ = crossings.outer_surface(
                part.vertices, part.faces[:, ::-1] if void else part.faces)
        except ValueError as error:
            raise ValueError(f"the surface passes through itself and {error}; "
                             f"{REPAIR_HINT}") from None
        vertices.append(points)
        faces.append((triangles[:, ::-1] if void else triangles) + offset)
        offset += len(points)
    result = trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False,
                             validate=False)
    result.remove_unreferenced_vertices()
    near = mesh.vertices[mesh.faces[within[0]]].reshape(-1, 3).mean(axis=0)
    changes.append(f"resolved the surface passing through itself "
                   f"({_n(len(within), 'crossing face pair')}, the first near "
                   f"({near[0]:.1f}, {near[1]:.1f}, {near[2]:.1f}) mm): kept the outer surface "
                   f"(volume {mesh.volume:.6g} → {result.volume:.6g} mm³)")
    return result


def _unite_overlaps(mesh, changes):
    """Bodies that overlap (a handle pushed into a teapot) united into one solid, so that volumes
    and cuts see the real material. Left alone when the model has voids, or without manifold3d."""
    labels = _body_labels(mesh.faces)
    bodies = labels.max() + 1
    if bodies == 1:
        return mesh
    volume = _body_volumes(mesh.vertices, mesh.faces, labels, bodies)
    if (volume <= 0).any() or not _boxes_overlap(mesh, labels, bodies):
        return mesh
    try:
        import manifold3d
    except ImportError:
        return mesh
    parts = [to_manifold(mesh.submesh([labels == b], append=True)) for b in range(bodies)]
    union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)
    if union.volume() >= volume.sum() * (1 - 1e-9):
        return mesh
    united = from_manifold(union)
    left = _body_labels(united.faces).max() + 1
    changes.append(f"united {bodies} overlapping bodies into {left} "
                   f"(volume {volume.sum():.6g} → {united.volume:.6g} mm³)")
    return united


def _boxes_overlap(mesh, labels, bodies):
    """Whether the bounding boxes of any two bodies overlap (else no boolean is needed)."""
    corners = mesh.vertices[mesh.faces].reshape(-1, 3)
    body = np.repeat(labels, 3)
    low = np.full((bodies, 3), np.inf)
    high = np.full((bodies, 3), -np.inf)
    np.minimum.at(low, body, corners)
    np.maximum.at(high, body, corners)
    overlap = (low[:, None] < high[None]).all(axis=2) & (low[None] < high[:, None]).all(axis=2)
    np.fill_diagonal(overlap, False)
    return bool(overlap.any())


# ---------------------------------------------------------------------------------------------
# Cutting

def to_manifold(mesh):
    """A manifold3d.Manifold of a closed trimesh, in double precision when manifold3d has it."""
    import manifold3d
    # fresh writeable C arrays: the bindings refuse read-only ones (trimesh's cached views)
    if hasattr(manifold3d, "Mesh64"):
        data = manifold3d.Mesh64(vert_properties=np.array(mesh.vertices, np.float64, order="C"),
                                 tri_verts=np.array(mesh.faces, np.uint64, order="C"))
    else:   # older manifold3d: float32 positions, ~1e-7 relative
        data = manifold3d.Mesh(vert_properties=np.array(mesh.vertices, np.float32, order="C"),
                               tri_verts=np.array(mesh.faces, np.uint32, order="C"))
    solid = manifold3d.Manifold(data)
    if solid.status() != manifold3d.Error.NoError:
        raise ValueError(f"manifold3d refuses the mesh ({solid.status().name}): it is not a "
                         f"closed, oriented surface; {REPAIR_HINT}")
    return solid


def from_manifold(solid):
    """A trimesh (positions only) of a manifold3d.Manifold."""
    data = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    vertices = np.array(np.asarray(data.vert_properties)[:, :3], np.float64)
    return trimesh.Trimesh(vertices, np.array(data.tri_verts, np.int64), process=False)


def cut_pieces(mesh, plan):
    """{leaf: trimesh.Trimesh}: the closed pieces of the closed ``mesh`` that ``plan`` makes.

    Walks the cuts in the order they were made, splitting each part once (both halves from one
    manifold3d split), so every node of the BSP tree is computed once.
    Raises RuntimeError naming the leaf when a piece comes out open or empty."""
    parts = {0: to_manifold(mesh)}
    for k, cut in enumerate(plan.cuts):
        if cut.part not in parts:
            raise ValueError(f"cut {k} splits part {cut.part}, which no earlier cut made")
        normal = np.asarray(cut.normal, float)
        length = np.linalg.norm(normal)
        # manifold3d's offset is a distance along the unit normal
        above, below = parts.pop(cut.part).split_by_plane(normal / length, cut.offset / length)
        parts[cut.above], parts[cut.below] = above, below
    pieces = {}
    for leaf in plan.leaves:
        piece = from_manifold(parts[leaf])
        if not piece.is_watertight or not piece.volume > 0:
            raise RuntimeError(f"piece {leaf} is {'empty' if piece.is_empty else 'not closed'} "
                               "after cutting: the plan does not fit this mesh")
        pieces[leaf] = piece
    return pieces


def cut_cell(mesh, steps):
    """The closed piece of the closed ``mesh`` inside one BSP cell, steps = [(normal, offset,
    side)] with side −1 for n·x ≤ offset (what a Piece feature recomputes from its planes).
    Raises RuntimeError when nothing, or no closed solid, is left."""
    solid = to_manifold(mesh)
    for normal, offset, side in steps:
        normal = side * np.asarray(normal, float)
        length = np.linalg.norm(normal)
        solid = solid.trim_by_plane(normal / length, side * offset / length)  # keeps n·x ≥ d
    piece = from_manifold(solid)
    if piece.is_empty or not piece.volume > 0:
        raise RuntimeError("the cut planes leave nothing of this piece; move or delete a plane")
    if not piece.is_watertight:
        raise RuntimeError("the piece came out open after cutting")
    return piece


def prism_manifold(prism, matrix):
    """A manifold3d solid of a core.joints.Prism placed by ``matrix`` (4, 4). A circle becomes its
    inscribed polygon (core.joints.CIRCLE_SEGMENTS sides), for pins and holes alike, so the gap
    between a pin and its hole stays the clearance (times cos(π/48) at the flats)."""
    import manifold3d
    c = prism.chamfer
    levels = [(prism.z0 + (c if prism.both_ends else 0.0), 0.0), (prism.z1 - c, 0.0)]
    if c > 0:
        levels.append((prism.z1, c))
        if prism.both_ends:
            levels.append((prism.z0, c))
    points = np.vstack([np.column_stack([prism.outline(inset), np.full(len(prism.outline()), z)])
                        for z, inset in levels])
    solid = manifold3d.Manifold.hull_points(np.ascontiguousarray(points))
    return solid.transform(np.ascontiguousarray(np.asarray(matrix, float)[:3, :4]))


def join(mesh, fuse, cut, checks):
    """The closed ``mesh`` with the tools of ``fuse`` added and ``cut`` taken away, each tool a
    (core.joints.Prism, matrix (4, 4)); and for each of ``checks`` (same form) the volume of the
    check solid outside the mesh before the booleans, with its own volume: [(outside, total)]."""
    if not fuse and not cut and not checks:
        return mesh, []
    solid = to_manifold(mesh)
    outside = []
    for prism, matrix in checks:
        check = prism_manifold(prism, matrix)
        volume, total = (check - solid).volume(), check.volume()
        # a boolean's volume is exact to rounding; below zero the mesh bounds no single region
        # (its surface crosses itself), and what is outside cannot be told: fail, never pass
        if volume < -1e-9 * total:
            raise RuntimeError(f"a connector's check measured {volume:.3g} mm³ outside the piece: "
                               "its mesh does not bound a single region")
        outside.append((volume, total))
    for prism, matrix in fuse:
        solid = solid + prism_manifold(prism, matrix)
    for prism, matrix in cut:
        solid = solid - prism_manifold(prism, matrix)
    joined = from_manifold(solid)
    if not joined.is_watertight:
        raise RuntimeError("the piece came out open after adding its connectors")
    return joined, outside


# ---------------------------------------------------------------------------------------------
# Files

CORE_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
MODEL_REL = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"
CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" '
    'ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" '
    'ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>\n')
RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    f'<Relationship Target="/3D/3dmodel.model" Id="rel0" Type="{MODEL_REL}"/></Relationships>\n')


def three_mf(meshes):
    """{name: trimesh} as the bytes of one 3MF (core spec, millimetres), one object per mesh, all
    on the build plate where they are (cad.writers.write_3mf writes them). Made directly
    (trimesh's 3MF needs lxml, which the project does not require); coordinates keep full double
    precision."""
    out = io.StringIO()
    out.write(f'<?xml version="1.0" encoding="UTF-8"?>\n<model unit="millimeter" '
              f'xml:lang="en-US" xmlns="{CORE_NS}">\n<resources>\n')
    for ident, (name, mesh) in enumerate(meshes.items(), start=1):
        out.write(f'<object id="{ident}" name={quoteattr(str(name))} type="model">'
                  '<mesh>\n<vertices>\n')
        out.writelines('<vertex x="%r" y="%r" z="%r"/>\n' % tuple(v)
                       for v in np.asarray(mesh.vertices, float).tolist())
        out.write('</vertices>\n<triangles>\n')
        out.writelines('<triangle v1="%d" v2="%d" v3="%d"/>\n' % tuple(f)
                       for f in np.asarray(mesh.faces).tolist())
        out.write('</triangles>\n</mesh></object>\n')
    out.write('</resources>\n<build>\n')
    out.writelines(f'<item objectid="{i}"/>\n' for i in range(1, len(meshes) + 1))
    out.write('</build>\n</model>\n')
    package = io.BytesIO()
    with zipfile.ZipFile(package, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("[Content_Types].xml", CONTENT_TYPES)
        z.writestr("_rels/.rels", RELS)
        z.writestr("3D/3dmodel.model", out.getvalue())
    return package.getvalue()


def read_3mf(path):
    """{name: trimesh} of the mesh objects of a 3MF's root model (as three_mf makes them;
    components and build transforms are not applied)."""
    with zipfile.ZipFile(path) as z:
        rels = ElementTree.fromstring(z.read("_rels/.rels"))
        target = next((r.get("Target") for r in rels if r.get("Type") == MODEL_REL),
                      "/3D/3dmodel.model")
        root = ElementTree.fromstring(z.read(target.lstrip("/")))
    ns = {"m": CORE_NS}
    meshes = {}
    for obj in root.iterfind("m:resources/m:object", ns):
        mesh = obj.find("m:mesh", ns)
        if mesh is None:
            continue
        vertices = [[float(v.get(c)) for c in "xyz"]
                    for v in mesh.iterfind("m:vertices/m:vertex", ns)]
        faces = [[int(t.get(c)) for c in ("v1", "v2", "v3")]
                 for t in mesh.iterfind("m:triangles/m:triangle", ns)]
        meshes[obj.get("name") or obj.get("id")] = trimesh.Trimesh(
            np.array(vertices, float).reshape(-1, 3), np.array(faces, np.int64).reshape(-1, 3),
            process=False)
    return meshes

