"""Everything the search knows about one chop, built once from the input mesh and the settings:
the printer, Θ0 and d0, the objectives switched on, and the fields they read (distance field,
seam penalties, symmetry plane, stress)."""

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from . import objectives, obb, printpose

# Seam penalties of faces the user marked (paper Fig. 11); ambient occlusion lies in [0, 1].
AVOID_PENALTY = 10.0
PREFER_PENALTY = 0.0


@dataclass
class SearchSettings:
    printer: tuple                          # (x, y, z) mm the parts must fit
    beam_width: int = 4
    plane_spacing: float = 5.0              # mm between candidate offsets
    weights: dict = field(default_factory=lambda: dict(objectives.DEFAULT_WEIGHTS))
    diversity: float = 0.1                  # × printer diagonal: closer trees are pruned
    normal_count: int = 129                 # uniform directions (+ the part's 3 OBB axes)
    connector_radius: float = 5.0           # mm, circumradius the feasibility check assumes
    connector_length: float = None          # mm, across the cut; default 4 × radius
    min_wall: float = 1.2                   # mm of material around a connector
    connectors_required: bool = True        # False: a section without room for one is allowed
    thin_wall_joints: bool = False          # True: keys join walls too thin for a peg
    sliver_width: float = None              # mm: a section piece narrower joins nothing;
                                            # default: the thinnest the default joints join
    key_depth: float = None                 # mm the thinnest key's groove reaches; default:
                                            # the default connectors'
    fragility_normal: float = 0.95          # T_n
    fragility_tau: float = None             # mm; default 1.5 × connector diameter
    section_grid: int = 24                  # samples across a part's width on each plane
    face_penalty: np.ndarray = None         # (F,) per input triangle, NaN = unmarked (seam)
    upright: tuple = None                   # gravity is -upright; enables the structure term
    density: float = 1.24e-9                # tonne/mm³ (PLA)
    youngs_modulus: float = 3500.0          # MPa (PLA)
    workers: int = 0                        # processes for the normals; 0 = all cores
    overhang_deg: float = printpose.OVERHANG_DEG    # faces leaning out more than this from
                                                    # vertical need support
    time_limit: float = None                # s of beam search; then the best tree is finished
                                            # greedily (None: no limit)
    start_method: str = None                # "fork" or "spawn"; None: search.default_start_method

    def validate(self):
        if len(self.printer) != 3 or min(self.printer) <= 0:
            raise ValueError("printer size must be three positive lengths in mm")
        if self.beam_width < 1:
            raise ValueError("beam width must be at least 1")
        if self.normal_count < 1:
            raise ValueError("the number of normals must be at least 1")
        if not self.plane_spacing > 0:
            raise ValueError("plane spacing must be a positive length in mm")
        if not 0 < self.overhang_deg < 90:
            raise ValueError("the overhang angle must be between 0 and 90 degrees")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValueError("the time limit must be a positive number of seconds")
        unknown = set(self.weights) - {o.name for o in objectives.ALL_OBJECTIVES}
        if unknown:
            raise ValueError(f"unknown objective weight(s): {', '.join(sorted(unknown))}")


class Problem:
    """The search's view of the input: see the module docstring."""

    def __init__(self, mesh, settings):
        settings.validate()
        self.settings = settings
        self.printer = np.asarray(settings.printer, float)
        self.printer_volume = float(np.prod(self.printer))
        self.plane_spacing = float(settings.plane_spacing)
        extents, _ = obb.extents_in_frame(mesh.vertices, obb.minimum_obb_frame(mesh.vertices))
        self.theta0 = int(obb.theta(extents, self.printer)[0])
        self.volume = float(mesh.volume)
        self.overhang_deg = float(settings.overhang_deg)
        self.d0 = float(np.linalg.norm(extents))               # diagonal of the input's OBB
        self.weights = dict(settings.weights)
        if settings.upright is None:
            self.weights["structure"] = 0.0
        self.objectives = [o for o in objectives.ALL_OBJECTIVES if self.weights.get(o.name, 0.0)]
        enabled = {o.name for o in self.objectives}
        self.connector_radius = float(settings.connector_radius)
        self.connector_length = float(settings.connector_length if settings.connector_length
                                      else 4.0 * settings.connector_radius)
        self.min_wall = float(settings.min_wall)
        self.connectors_required = bool(settings.connectors_required)
        self.thin_wall_joints = bool(settings.thin_wall_joints)
        from .connectors import ConnectorSettings
        default = ConnectorSettings(min_wall=settings.min_wall)
        self.sliver_width = float(default.thinnest_wall if settings.sliver_width is None
                                  else settings.sliver_width)
        self.key_depth = float(default.thinnest_key_depth if settings.key_depth is None
                               else settings.key_depth)
        self.grid_size = int(settings.section_grid)
        self.fragility_normal = float(settings.fragility_normal)
        self.fragility_tau = float(settings.fragility_tau if settings.fragility_tau is not None
                                   else 3.0 * settings.connector_radius)
        self.fragility_rays = 2000
        self.needs_sections = bool(enabled & {"connector", "structure"})
        self.needs_fragility = "fragility" in enabled
        self.needs_connector = "connector" in enabled
        self.field = self.symmetry = self.stress = None
        if self.needs_sections:
            from .fields import connector_field
            self.field = connector_field(mesh, self.connector_radius, self.min_wall)
        if "symmetry" in enabled:
            from .symmetry import detect_symmetry
            self.symmetry = detect_symmetry(mesh)
            if self.symmetry is None:  # nothing to be symmetric about
                self.objectives = [o for o in self.objectives if o.name != "symmetry"]
        if "structure" in enabled:
            from .structure import StressField
            self.stress = StressField.from_mesh(mesh, np.asarray(settings.upright, float),
                                                density=settings.density,
                                                youngs_modulus=settings.youngs_modulus)
        self._vertex_penalty = self._penalties(mesh, "seam" in enabled)
        self._input_vertices = cKDTree(mesh.vertices)

    @staticmethod
    def ray_distance(mesh, origins, direction):
        from .fields import first_hit_distance
        return first_hit_distance(mesh, origins, direction)

    def _penalties(self, mesh, seam_on):
        """Seam penalty per input vertex: ambient occlusion (seams in occluded places cost less),
        overridden on the faces the user marked (a vertex takes the highest of its marks)."""
        if not seam_on:
            return np.ones(len(mesh.vertices))
        from .fields import ambient_occlusion
        penalty = ambient_occlusion(mesh)
        marks = self.settings.face_penalty
        if marks is not None:
            marks = np.asarray(marks, float)
            marked = ~np.isnan(marks)
            override = np.full(len(mesh.vertices), -np.inf)
            np.maximum.at(override, mesh.faces[marked].ravel(), np.repeat(marks[marked], 3))
            penalty = np.where(np.isfinite(override), override, penalty)
        return penalty

    def face_penalty(self, mesh, cell):
        """Seam penalty per face of a part: from the nearest input vertices; faces on the part's
        earlier cut planes are glued faces inside the assembly and cost nothing."""
        _, nearest = self._input_vertices.query(mesh.vertices)
        penalty = self._vertex_penalty[nearest][mesh.faces].mean(axis=1)
        tolerance = 1e-6 * self.d0
        for normal, offset, _ in cell:
            on_plane = np.abs(mesh.vertices @ np.asarray(normal) - offset) < tolerance
            penalty[on_plane[mesh.faces].all(axis=1)] = 0.0
        return penalty
