"""FreeCAD Mesh ↔ trimesh, for mesh sources and pieces."""

import numpy as np
import trimesh

import Mesh


def to_trimesh(mesh):
    """A trimesh (not processed further) of a FreeCAD Mesh.Mesh, in its placement."""
    points, facets = mesh.Topology
    vertices = np.array([(p.x, p.y, p.z) for p in points], float).reshape(-1, 3)
    return trimesh.Trimesh(vertices, np.array(facets, np.int64).reshape(-1, 3), process=False)


def to_freecad(mesh):
    """A FreeCAD Mesh.Mesh of a trimesh."""
    result = Mesh.Mesh()
    result.addFacets(mesh.vertices[mesh.faces].tolist())  # triangles by their corner points
    return result
