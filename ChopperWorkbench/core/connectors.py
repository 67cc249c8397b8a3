"""Where the connectors go (paper §3.3): after the search, every connected component of every
cross-section gets candidate sites, and simulated annealing (core.anneal) picks a subset.

A component here is exact: the plane's section of the input mesh (shapely polygons), clipped to
the cell of the part the plane cut, and split by the later cuts into the regions where one leaf
lies below and one above. A connector joins exactly those two leaves.

Sizes suit the section: each component takes the largest connector of a ladder from the
preferred circumradius down to the smallest allowed that has a site where it fits: the socket
(or dowel hole) enclosed by ``min_wall`` of material on every side, checked in the plane against
the exact section and in depth against the input's distance field (with one pitch of margin for
the field's error). A component too thin for the smallest peg takes a key (core.joints: a
rectangular tongue along the wall in a groove), checked exactly in depth too: its groove's
envelope must lie inside the sections of the piece at planes parallel to the cut, as deep as it
reaches (a thin wall is narrower than the field's pitch). The B-rep pieces are checked again
after they are built (cad side)."""

import math
import time
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.ops
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from . import anneal, joints
from .candidates import Surface, clip_region, plane_axes, polygons_of, section_region
from .plan import ABOVE, BELOW

KINDS = ("auto", "pentagon", "key", "dowel", "none")
SIZE_STEP = 0.8              # each rung of the size ladder is this much smaller than the last
MAX_SITES = 2000             # per component: a finer grid adds time, not better placements
EXACT_SITES = 200            # per component and size: sites the field refused, checked exactly


@dataclass
class ConnectorSettings:
    kind: str = "auto"              # auto (pentagon, key where no peg fits) | pentagon (peg +
                                    # socket) | key (tongue + groove) | dowel (holes + pin) | none
    radius: float = 5.0             # preferred circumradius, mm
    min_radius: float = 2.0         # the smallest a thin section may shrink it to, mm
    length: float = None            # how far it reaches into the mating piece; default 2 × radius
    clearance: float = 0.2          # radial gap between peg and socket walls, mm
    depth_clearance: float = 0.3    # gap at the socket's bottom, mm
    min_wall: float = 1.2           # material around every socket, mm
    seed: int = 0

    def validate(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown connector type '{self.kind}'; use one of {', '.join(KINDS)}")
        for name in ("radius", "min_radius", "min_wall"):
            if not getattr(self, name) > 0:
                raise ValueError(f"connector {name.replace('_', ' ')} must be a positive length")
        if self.length is not None and not self.length > 0:
            raise ValueError("connector length must be a positive length")
        if self.clearance < 0 or self.depth_clearance < 0:
            raise ValueError("clearances cannot be negative")

    def search_room(self):
        """SearchSettings fields that make the search keep room for the smallest connector:
        its socket's radius, a reach (±length/2 on both sides) past the socket's depth, its
        wall, and the fragility threshold τ = 1.5 × its diameter (paper §3.2.3). A section
        without room for it is not refused but costs half a part (objectives.py,
        MISSING_CONNECTOR_PARTS): among as many parts, cuts that leave every section a
        connector win, and a model too thin for any still chops, glued there (the command
        line then exits 2 unless told that is fine). Where keys will join a wall too thin for
        a peg (auto, key), such a wall costs a twentieth of a part (KEYED_CONNECTOR_PARTS)."""
        smallest = min(self.min_radius, self.radius)
        depth = smallest / self.radius * self.full_length + self.depth_clearance
        return {"connector_radius": self.hole_radius(smallest),
                "connector_length": 2.0 * depth, "min_wall": self.min_wall,
                "fragility_tau": 3.0 * smallest, "sliver_width": self.thinnest_wall,
                "key_depth": self.thinnest_key_depth,
                "connectors_required": False, "thin_wall_joints": self.keys}

    @property
    def thinnest_wall(self):
        """The narrowest section (mm) a joint of this setting joins: the thinnest key's groove
        with its walls (1.5 × min_wall + 2 × clearance: 2.2 mm at the defaults), or without
        keys, the smallest socket with its walls. Narrower pieces of a section are slivers."""
        if self.keys:
            r = self.scales("key")[-1] * self.radius
            return 2 * (joints.KEY_HALF_WIDTH * r + self.clearance
                        + joints.key_wall(r, self.min_wall))
        smallest = min(self.min_radius, self.radius)
        return 2 * (self.hole_radius(smallest, "pentagon" if self.kind == "auto" else None)
                    + self.min_wall)

    @property
    def thinnest_key_depth(self):
        """How far (mm) the thinnest key's groove reaches behind the cut: a thin section takes a
        key only where the wall runs on that far on both sides."""
        height, _ = self.key_size(self.scales("key")[-1] * self.radius)
        return height + self.depth_clearance

    @property
    def full_length(self):
        return float(self.length if self.length else 2.0 * self.radius)

    @property
    def pegs(self):
        """Whether components take pegs (or dowels) where they fit."""
        return self.kind in ("auto", "pentagon", "dowel")

    @property
    def keys(self):
        """Whether components take keys: all (key), or those too thin for a peg (auto)."""
        return self.kind in ("auto", "key")

    def scales(self, kind=None):
        """Sizes tried, as fractions of (radius, length): 1, 0.8, 0.64 … down to min_radius;
        for keys down to the thinnest key (joints.KEY_MIN_WALL × min_wall wide)."""
        if kind == "key":
            smallest = min(joints.KEY_MIN_WALL * self.min_wall / (2 * joints.KEY_HALF_WIDTH),
                           self.radius) / self.radius
        else:
            smallest = min(self.min_radius, self.radius) / self.radius
        ladder = []
        s = 1.0
        while s > smallest * (1 + 1e-9):
            ladder.append(s)
            s *= SIZE_STEP
        return ladder + [smallest]

    def hole_radius(self, radius, kind=None):
        """Circumradius of the socket/hole/groove for a connector of circumradius ``radius``
        (of kind ``kind``; default this setting's, a peg for auto)."""
        kind = kind or self.kind
        if kind == "key":
            slot = joints.groove(radius, 1.0, self.clearance, self.depth_clearance)
            return math.hypot(slot.radius, slot.half_width)
        make = joints.hole if kind == "dowel" else joints.socket
        return make(radius, 1.0, self.clearance, self.depth_clearance).radius

    def reach(self, radius):
        """How far (mm) a connector of circumradius ``radius`` reaches into the mating piece."""
        return radius / self.radius * self.full_length

    def key_size(self, radius):
        """(height, groove wall) mm of a key of half-length ``radius``."""
        return joints.KEY_REACH * self.reach(radius), joints.key_wall(radius, self.min_wall)


@dataclass(eq=False)          # compared by identity: it holds arrays and a polygon
class Component:
    """One connected component of one cross-section, between leaf ``below`` and leaf ``above``."""
    cut: int
    below: int
    above: int
    area: float                 # mm²
    centre: np.ndarray          # (3,) a point inside it, mm
    scale: float = None         # chosen size as a fraction of the preferred; None: none fits
    kind: str = None            # the connector type it takes: a peg ("pentagon"), "dowel" where
                                # no peg would leave its piece fitting the printer, "key" where
                                # the wall is too thin for a peg
    reason: str = None          # why it has no connector
    polygon: Polygon = field(default=None, repr=False)   # in the plane's (u, v) coordinates

    def to_dict(self):
        return {"cut": self.cut, "below": self.below, "above": self.above,
                "area_mm2": self.area, "centre_mm": [float(c) for c in self.centre],
                "scale": self.scale, "type": self.kind, "reason": self.reason}


@dataclass(eq=False)
class Connector:
    """One connector: its base centre on the cut plane and its axis, from the male (peg) piece
    into the female (socket) piece. For a dowel both pieces hold a hole; ``male`` is the below
    one by convention. A key runs along ``direction`` (in the plane; None for the others)."""
    cut: int
    component: int              # index into Layout.components
    position: np.ndarray        # (3,) mm, on the plane
    axis: np.ndarray            # (3,) unit, ± the cut's normal
    male: int                   # leaf numbers
    female: int
    scale: float                # circumradius = scale × preferred radius, length likewise
    kind: str = "pentagon"
    direction: np.ndarray = None

    def to_dict(self):
        return {"cut": self.cut, "component": self.component, "type": self.kind,
                "position_mm": [float(c) for c in self.position],
                "axis": [float(c) for c in self.axis], "male": self.male,
                "female": self.female, "scale": self.scale,
                **({} if self.direction is None else
                   {"direction": [float(c) for c in self.direction]})}


@dataclass
class Layout:
    components: list
    connectors: list
    seconds: dict               # {"sites": s, "anneal": s}
    wanted: bool = True         # False: glue only (kind "none"), so none is missing
    unblock: object = field(default=None, repr=False)   # connectors -> connectors (_unblocked)

    def place_again(self):
        """Connectors for the components that had one and lost it (the pieces' check refused
        it), each on the next rung of its ladder down from the one refused, at a site that
        meets no other connector: added to ``connectors`` and returned."""
        if self.unblock is None:
            return []
        before = {id(j) for j in self.connectors}
        self.connectors = self.unblock(self.connectors)
        return [j for j in self.connectors if id(j) not in before]

    def missing(self):
        """Components with no connector, and why: [(Component, reason)]."""
        if not self.wanted:
            return []
        joined = {c.component for c in self.connectors}
        return [(c, c.reason or "the placement left it without a connector")
                for k, c in enumerate(self.components) if k not in joined]


def layout(mesh, plan, settings, printer=None, field=None, margin=0.0):
    """Connectors for a plan: ``mesh`` the closed input (mm), ``settings`` ConnectorSettings,
    ``printer`` (3,) mm the pieces must still fit with their pegs (None: not checked), ``field``
    a DistanceField of the mesh (built here when not given), ``margin`` how far (mm) the real
    surface may be from the mesh's (a B-rep's tessellation error). Returns a Layout."""
    settings.validate()
    started = time.perf_counter()
    components = cross_sections(mesh, plan)
    if settings.kind == "none" or not components:
        return Layout(components, [], {"sites": 0.0, "anneal": 0.0}, settings.kind != "none")
    if field is None:
        from .fields import connector_field
        room = settings.search_room()      # the field the search used: same socket and wall
        field = connector_field(mesh, room["connector_radius"], room["min_wall"])
    leaf_meshes = None
    if printer is not None and settings.kind != "dowel":
        from . import meshcut
        leaf_meshes = meshcut.cut_pieces(mesh, plan)
    boxes = None if leaf_meshes is None else _leaf_boxes(leaf_meshes, plan)
    levels = _Levels(mesh, plan)
    sites = [_sites(plan, c, settings, field, levels, margin, boxes, printer) for c in components]
    sited = time.perf_counter()
    positions = np.vstack([s[0] for s in sites] + [np.empty((0, 3))])
    axes = np.vstack([s[1] for s in sites] + [np.empty((0, 3))])
    both_sides = np.concatenate([s[2] for s in sites] + [np.empty(0, bool)])
    directions = np.vstack([s[3] for s in sites] + [np.empty((0, 3))])
    owner = np.concatenate([np.full(len(s[0]), k) for k, s in enumerate(sites)] + [[]]).astype(int)
    scale = np.array([c.scale or 0.0 for c in components])
    radius = scale * settings.radius
    reach, envelope = _reach_and_envelope(
        scale[owner], np.array([c.kind for c in components], object)[owner], settings)
    pairs = interfering_pairs(positions, axes, reach, envelope,
                              plane=np.array([c.cut for c in components])[owner])
    area = np.array([c.area for c in components])
    chosen = anneal.place(positions, owner, radius, area, pairs, seed=settings.seed)
    connectors, dowel_room = [], []
    for i in chosen:
        connectors.append(_connector(plan, components, int(owner[i]), positions[i], axes[i],
                                     directions[i]))
        dowel_room.append(bool(both_sides[i]))
    if boxes is not None:
        connectors = _fit_pegs(plan, connectors, dowel_room, components, boxes, printer,
                               settings)
        connectors = _pegs_off_the_bed(plan, connectors, dowel_room, leaf_meshes, components,
                                       boxes, printer, settings,
                                       (positions, both_sides, owner))
        connectors = _without_interference(connectors, settings)
    def unblock(connectors):
        connectors = _unblocked(plan, components, connectors, settings,
                                lambda c, below: _sites(plan, c, settings, field, levels, margin,
                                                        boxes, printer, below=below))
        for k, c in enumerate(components):
            if (c.scale is not None and not c.reason
                    and not any(j.component == k for j in connectors)):
                c.reason = ("every site, at every size down to the smallest, interferes with a "
                            "connector of another cut")
        return connectors

    return Layout(components, unblock(connectors),
                  {"sites": sited - started, "anneal": time.perf_counter() - sited},
                  unblock=unblock)


def _normal(plan, k):
    return np.asarray(plan.cuts[k].normal, float)


def _connector(plan, components, k, position, axis, direction):
    """Component k's connector at a site: the socket in the piece its axis points into."""
    c = components[k]
    female_above = axis @ _normal(plan, c.cut) > 0
    return Connector(c.cut, k, position, axis, male=c.below if female_above else c.above,
                     female=c.above if female_above else c.below, scale=float(c.scale),
                     kind=c.kind, direction=direction if c.kind == "key" else None)


def _reach_and_envelope(scale, kind, settings):
    """Per connector of size ``scale`` (× the preferred) and ``kind`` (n,): how far its holes
    reach along its axis, (n, 2) mm from its base, and the radius of the capsule that must stay
    clear of every other's, mm (a key's: round its groove's envelope)."""
    radius = np.asarray(scale, float) * settings.radius
    kind = np.asarray(kind, object)
    dowel, key = kind == "dowel", kind == "key"
    height = np.where(key, joints.KEY_REACH, 1.0) * scale * settings.full_length
    depth = height + settings.depth_clearance
    reach = np.stack([np.where(dowel, -depth, 0.0), depth], axis=-1)
    hole = np.where(dowel, settings.hole_radius(radius, "dowel"),
                    settings.hole_radius(radius, "pentagon"))
    wall = np.full(len(radius), settings.min_wall)
    for i in np.flatnonzero(key):
        hole[i] = settings.hole_radius(radius[i], "key")
        wall[i] = settings.key_size(radius[i])[1]
    return reach, hole + 0.5 * wall


def _unblocked(plan, components, connectors, settings, sites_below):
    """The connectors, plus one for each component that had sites but got none because every
    site met a connector of another cut: it tries the next smaller sizes, then keys
    (sites_below(component, (kind, scale)) gives the sites of the next rung down the ladder,
    setting the component's scale and kind), taking the site farthest from the connectors
    already placed that meets none of them."""
    connectors = list(connectors)
    for k, c in enumerate(components):
        if c.scale is None or c.reason or any(j.component == k for j in connectors):
            continue
        while True:
            positions, axes, _, directions = sites_below(c, (c.kind, c.scale))
            if not len(positions):
                c.reason = None     # not too thin: blocked (the reason is set by the caller)
                break
            clear = _clear_sites(positions, axes, c, connectors, settings)
            if clear.any():
                ok = np.flatnonzero(clear)
                if connectors:      # the clear site farthest from those placed
                    placed = cKDTree([j.position for j in connectors])
                    ok = ok[np.argsort(-placed.query(positions[ok])[0], kind="stable")]
                best = ok[0]
                connectors.append(_connector(plan, components, k, positions[best], axes[best],
                                             directions[best]))
                break
    return connectors


@dataclass
class _Sized:
    """What _clear_sites reads of a component: the size and kind of its connectors."""
    scale: float
    kind: str


def _clear_sites(positions, axes, component, connectors, settings):
    """(s,) whether a connector of the component at each site meets none of ``connectors``."""
    if not connectors:
        return np.ones(len(positions), bool)
    count = len(positions)
    scale = np.concatenate([np.full(count, component.scale), [j.scale for j in connectors]])
    kind = np.array([component.kind] * count + [j.kind for j in connectors], object)
    reach, envelope = _reach_and_envelope(scale, kind, settings)
    pairs = interfering_pairs(np.vstack([positions, [j.position for j in connectors]]),
                              np.vstack([axes, [j.axis for j in connectors]]), reach, envelope)
    clear = np.ones(count, bool)
    for a, b in np.asarray(pairs, int).reshape(-1, 2):
        if (a < count) != (b < count):          # a site against a placed connector
            clear[min(a, b)] = False
    return clear


def cross_sections(mesh, plan):
    """The components of every cut's cross-section, split by the later cuts: [Component]."""
    components = []
    surface = Surface(mesh)
    for k, cut in enumerate(plan.cuts):
        normal = np.asarray(cut.normal, float)
        axes = plane_axes(normal)
        section = section_region(surface, normal, cut.offset)
        if section.is_empty:
            continue
        extent = 4.0 * float(np.linalg.norm(np.ptp(mesh.bounds, axis=0))) + 1.0
        section = clip_region(section, plan_cell(plan, cut.part), normal, cut.offset, extent)
        below, above = _leaves_under(plan, k, BELOW), _leaves_under(plan, k, ABOVE)
        for low, low_steps in below:
            low_region = clip_region(section, low_steps, normal, cut.offset, extent)
            if low_region.is_empty:
                continue
            for high, high_steps in above:
                region = clip_region(low_region, high_steps, normal, cut.offset, extent)
                for polygon in polygons_of(region):
                    if polygon.area <= 1e-9 * max(section.area, 1e-12):
                        continue
                    point = polygon.representative_point()
                    centre = cut.offset * normal + point.x * axes[0] + point.y * axes[1]
                    components.append(Component(k, low, high, float(polygon.area), centre,
                                                polygon=polygon))
    return components


def plan_cell(plan, part):
    """[(normal, offset, side)] bounding a part of the plan."""
    return [(plan.cuts[k].normal, plan.cuts[k].offset, side) for k, side in plan.path(part)]


def _leaves_under(plan, k, side):
    """[(leaf, steps below cut k)] of the leaves on one side of cut k."""
    found = []
    for leaf in plan.leaves:
        path = plan.path(leaf)
        if (k, side) in path:
            later = path[path.index((k, side)) + 1:]
            found.append((leaf, [(plan.cuts[j].normal, plan.cuts[j].offset, s) for j, s in later]))
    return found


def _sites(plan, component, settings, field, levels, margin=0.0, boxes=None, printer=None,
           below=None):
    """Candidate sites of one component at the largest size that fits it (below the rung
    ``below`` = (kind, scale) when given: a smaller peg, then keys): (positions (s, 3), axes
    (s, 3), room for a dowel's holes on both sides (s,), directions (s, 3) of keys), and
    component.scale / kind / reason set. Each site's axis points into the piece that holds the
    socket: the one above when both could. With ``boxes`` (see _leaf_boxes), a peg must also
    leave its piece fitting the printer; where none can, the component takes dowels. ``levels``
    (_Levels) gives the sections that check a key's depth."""
    below_kind, below_scale = below if below is not None else (None, None)
    if settings.pegs and below_kind != "key":
        found = _peg_sites(plan, component, settings, field, levels, margin, boxes, printer,
                           below_scale)
        if found is not None:
            return found
    if settings.keys:
        found = _key_sites(plan, component, settings, levels, margin, boxes, printer,
                           below_scale if below_kind == "key" else None)
        if found is not None:
            return found
    component.reason = _no_room(component, settings, margin)
    return np.empty((0, 3)), np.empty((0, 3)), np.empty(0, bool), np.empty((0, 3))


def _peg_sites(plan, component, settings, field, levels, margin, boxes, printer, below):
    """_sites for pegs (or dowels) smaller than ``below`` (a scale); None where none fits."""
    k = component.cut
    cut = plan.cuts[k]
    normal = np.asarray(cut.normal, float)
    axes = plane_axes(normal)
    polygon = component.polygon
    spacing = _spacing(polygon, settings.radius)
    cells = {BELOW: _leaf_cell(plan, component.below, k), ABOVE: _leaf_cell(plan, component.above, k)}
    dowel = None        # (scale, points, sites) for pins where pegs have room but do not fit
    for scale in settings.scales():
        if below is not None and scale >= below * (1 - 1e-9):
            continue
        r = scale * settings.radius
        hole = settings.hole_radius(r)
        needed = hole + settings.min_wall + margin
        # In the plane, exactly: the section shrunk by the socket and its wall.
        u, v = _inset_samples(polygon, needed, spacing)
        if not len(u):
            continue
        points = cut.offset * normal + u[:, None] * axes[0] + v[:, None] * axes[1]
        t1 = scale * settings.full_length + settings.depth_clearance
        deep, ok = {}, {}     # room for the socket on that side; and the peg fits the printer
        for side in (ABOVE, BELOW):
            deep[side] = np.ones(len(points), bool)
            # A socket reaches t1 into one side; a dowel's holes reach t1 into both.
            for t in np.linspace(0.0, t1, int(np.ceil(t1 / (0.5 * hole))) + 1):
                if deep[side].any():
                    where = points[deep[side]] + (side * t) * normal
                    depth = _depth(field, cells[side], where)
                    deep[side][deep[side]] = depth >= needed
            # The field errs by a pitch, which a wall not much thicker than the socket does not
            # have: where it says no, ask the sections (a few sites, evenly spread).
            doubt = np.flatnonzero(~deep[side])[::max(1, int(np.sum(~deep[side])) // EXACT_SITES)]
            if len(doubt):
                discs = shapely.buffer(shapely.points(u[doubt], v[doubt]),
                                       needed / math.cos(math.pi / 16), quad_segs=4)
                leaf = component.above if side == ABOVE else component.below
                deep[side][doubt] = levels.contain(k, leaf, side, t1 + settings.min_wall,
                                                   0.5 * hole, discs)
            ok[side] = deep[side].copy()
            if boxes is not None and ok[side].any():   # the peg sticks out of the other piece
                male = component.below if side == ABOVE else component.above
                ok[side][ok[side]] = _peg_fits(boxes[male], points[ok[side]], side * normal,
                                               axes, r, t1 - settings.depth_clearance, printer)
        if settings.kind == "dowel":
            usable = deep[ABOVE] & deep[BELOW]
            direction = np.ones(len(points))
        else:
            usable = ok[ABOVE] | ok[BELOW]
            direction = np.where(ok[ABOVE], 1.0, -1.0)
        both = deep[ABOVE] & deep[BELOW]
        if usable.any():
            component.scale = float(scale)
            component.kind = "dowel" if settings.kind == "dowel" else "pentagon"
            return points[usable], direction[usable, None] * normal, both[usable], \
                np.zeros((np.count_nonzero(usable), 3))
        if dowel is None and both.any():
            dowel = (scale, points[both])
    if dowel is not None:   # a pin, a piece of its own, sticks out of neither piece
        component.scale, component.kind = float(dowel[0]), "dowel"
        count = len(dowel[1])
        return dowel[1], np.tile(normal, (count, 1)), np.ones(count, bool), np.zeros((count, 3))
    return None


def _key_sites(plan, component, settings, levels, margin, boxes, printer, below):
    """_sites for keys smaller than ``below`` (a scale); None where none fits. A key runs along
    the wall: across the direction to the section's nearest edge. Its groove's envelope must lie
    in the female piece's sections down to the groove's bottom wall, its footprint in the male
    piece's down to its wall, exactly (shapely, sections at planes parallel to the cut)."""
    k = component.cut
    cut = plan.cuts[k]
    normal = np.asarray(cut.normal, float)
    axes = plane_axes(normal)
    polygon = component.polygon
    c, dc = settings.clearance, settings.depth_clearance
    leaf = {ABOVE: component.above, BELOW: component.below}
    for scale in settings.scales("key"):
        if below is not None and scale >= below * (1 - 1e-9):
            continue
        r = scale * settings.radius
        half_width = joints.KEY_HALF_WIDTH * r
        height, wall = settings.key_size(r)
        envelope = (r + c + wall + margin, half_width + c + wall + margin)
        u, v = _inset_samples(polygon, envelope[1], _spacing(polygon, r))
        if not len(u):
            continue
        centres = np.column_stack([u, v])
        along = _along_wall(polygon, centres)
        outline = _rectangles(centres, along, *envelope)
        fits = shapely.contains(polygon, outline)
        centres, along, outline = centres[fits], along[fits], outline[fits]
        if not len(centres):
            continue
        footprint = _rectangles(centres, along, r, half_width)
        ok = {}
        for side in (ABOVE, BELOW):
            deep = levels.contain(k, leaf[side], side, height + dc + wall, 0.5 * half_width,
                                  outline)
            rooted = levels.contain(k, leaf[-side], -side, wall, 0.5 * half_width, footprint)
            ok[side] = deep & rooted
        points = cut.offset * normal + centres[:, :1] * axes[0] + centres[:, 1:] * axes[1]
        if boxes is not None:           # the tongue sticks out of the male piece
            for side in (ABOVE, BELOW):
                if ok[side].any():
                    ok[side][ok[side]] = _peg_fits(boxes[leaf[-side]], points[ok[side]],
                                                   side * normal, axes, r, height, printer)
        usable = ok[ABOVE] | ok[BELOW]
        if usable.any():
            component.scale, component.kind = float(scale), "key"
            direction = np.where(ok[ABOVE], 1.0, -1.0)[usable, None] * normal
            along3 = along[usable, :1] * axes[0] + along[usable, 1:] * axes[1]
            return points[usable], direction, np.zeros(len(direction), bool), along3
    return None


def _along_wall(polygon, centres):
    """(s, 2) unit directions in the plane along the wall at each centre: across the line to
    the nearest point of the section's edge."""
    edge = polygon.boundary
    nearest = shapely.get_coordinates(shapely.shortest_line(shapely.points(centres), edge))[1::2]
    across = centres - nearest
    length = np.linalg.norm(across, axis=1)
    across = np.where(length[:, None] > 1e-12, across / np.maximum(length, 1e-300)[:, None],
                      [1.0, 0.0])
    return np.column_stack([-across[:, 1], across[:, 0]])


def _rectangles(centres, along, half_length, half_width):
    """shapely rectangles (s,) centred on ``centres`` (s, 2), long side along ``along``."""
    across = np.column_stack([-along[:, 1], along[:, 0]])
    a, b = half_length * along, half_width * across
    corners = np.stack([centres + a + b, centres - a + b, centres - a - b, centres + a - b],
                       axis=1)
    return shapely.polygons(corners)


class _Levels:
    """Sections of the mesh at planes parallel to a cut, each clipped to one leaf's cell,
    cached: they check in depth a key's groove and footprint (exactly, where a distance field
    of a thin wall would not)."""

    def __init__(self, mesh, plan):
        self.mesh, self.plan, self.cache = mesh, plan, {}
        self.surface = Surface(mesh)

    def region(self, k, leaf, t):
        key = (k, leaf, round(t, 6))
        if key not in self.cache:
            cut = self.plan.cuts[k]
            normal = np.asarray(cut.normal, float)
            section = section_region(self.surface, normal, cut.offset + t)
            extent = 4.0 * float(np.linalg.norm(np.ptp(self.mesh.bounds, axis=0))) + 1.0
            region = clip_region(section, _leaf_cell(self.plan, leaf, k), normal,
                                 cut.offset + t, extent) if not section.is_empty else section
            self.cache[key] = region
        return self.cache[key]

    def contain(self, k, leaf, side, depth, step, shapes):
        """(s,) whether each shape (in the cut's (u, v)) lies in the leaf's sections from just
        off the cut to ``depth`` mm on ``side``, planes at most ``step`` apart."""
        inside = np.ones(len(shapes), bool)
        pitch = 2.0 ** math.floor(math.log2(max(step, 1e-3)))   # shared by the sizes tried
        planes = joints.OFF_PLANE_MM + pitch * np.arange(int(np.ceil(depth / pitch)))
        for t in np.append(planes[planes < depth], depth):
            if not inside.any():
                break
            region = self.region(k, leaf, side * t)
            if region.is_empty:
                return np.zeros(len(shapes), bool)
            inside[inside] = shapely.contains(region, shapes[inside])
        return inside


def _no_room(component, settings, margin):
    """Why the component has no connector of any kind it may take."""
    widest = _inscribed_radius(component.polygon)
    smallest = min(settings.min_radius, settings.radius)
    if settings.keys:
        height, wall = settings.key_size(settings.scales("key")[-1] * settings.radius)
        thinnest = settings.thinnest_wall + 2 * margin
        if 2 * widest < thinnest:
            return (f"too thin for a connector: the thinnest key needs a {thinnest:.1f} mm wall "
                    f"and the section is {2 * widest:.1f} mm at its widest")
        return (f"no room behind the section for a key's groove {height + settings.depth_clearance:.1f} "
                f"mm deep with {wall:g} mm walls (the wall turns or ends within that depth)")
    if widest < settings.hole_radius(smallest) + settings.min_wall + margin:
        return (f"too thin for a connector of circumradius {smallest:g} mm with "
                f"{settings.min_wall:g} mm walls (widest inscribed radius {widest:.1f} mm)")
    return (f"no room behind the section for a socket {smallest:g} mm across and "
            f"{settings.reach(smallest):g} mm deep")


STANDING = ("pentagon", "key")      # the joints that stand out of their (male) piece


def _fit_pegs(plan, connectors, dowel_room, components, boxes, printer, settings):
    """Pegs and keys of several cuts can together push a piece past the printer where each
    alone did not (keys on both ends of a board cut to the printer's length: IKEA Lack's shelf
    with one 5 mm size): turn the components whose joints reach farthest out into dowels (a pin
    sticks out of no piece), one at a time, until every piece fits. A connector whose site has
    no room for a dowel's second hole is dropped. Returns the connectors kept."""
    connectors = list(connectors)
    room = {id(j): r for j, r in zip(connectors, dowel_room)}
    while True:
        overflow = None
        for leaf, box in boxes.items():
            pegs = [j for j in connectors if j.kind in STANDING and j.male == leaf]
            if pegs and _grown_theta(box, pegs, settings, printer) > 1:
                overflow = (box, pegs)
                break
        if overflow is None:
            return connectors
        box, pegs = overflow
        # Prefer a component whose sites can take dowels, then the one reaching farthest out.
        worst = max({j.component for j in pegs}, key=lambda k: (
            any(room[id(j)] for j in pegs if j.component == k),
            _overhang(box, [j for j in pegs if j.component == k], settings)))
        component = components[worst]
        component.kind = "dowel"
        normal = _normal(plan, component.cut)
        kept = []
        for j in connectors:
            if j.component != worst:
                kept.append(j)
            elif room[id(j)]:
                j.kind, j.axis, j.male, j.female = "dowel", normal, component.below, component.above
                kept.append(j)
        connectors = kept
        if not any(j.component == worst for j in connectors):
            component.reason = ("its pegs or keys would make a piece too big for the "
                                "printer, and a dowel's holes have no room")


def _cut_faces(plan, leaf):
    """[(outward normal (3,), offset)] of the leaf's cut faces."""
    faces = []
    for k, side in plan.path(leaf):
        sign = 1.0 if side == BELOW else -1.0       # below keeps n·x ≤ d: out of it is +n
        faces.append((sign * _normal(plan, k), sign * plan.cuts[k].offset))
    return faces


def _print_downs(plan, pieces, printer):
    """{leaf: the direction into the bed of the pose its piece prints best in without pegs}
    (core.printpose.best_pose: not tall, a flat face down, the least support, a cut face)."""
    from . import printpose
    return {leaf: printpose.best_pose(pieces[leaf].vertices, pieces[leaf].faces, printer,
                                      cuts=_cut_faces(plan, leaf)).down
            for leaf in plan.leaves}


def _on_the_bed(joints, downs):
    """Whether a peg or key of ``joints`` points into the bed of its piece's pose (``downs``):
    it cannot print there, and the piece would print in a worse pose."""
    from .printpose import PEG_DOWN_DEG
    limit = math.sin(math.radians(PEG_DOWN_DEG))
    return any(j.kind in STANDING and float(j.axis @ downs[j.male]) > limit for j in joints)


# A way to join a section must print this much better (support volume, × and + mm³) to be taken
# over the one placed, and pins over turned pegs: a near tie keeps what is simpler.
BETTER_FRACTION, BETTER_MM3 = 0.05, 1000.0


def _print_cost(plan, leaf, piece, joints, printer):
    """How badly the piece prints with its pegs and keys among ``joints``: its best pose's
    support volume (mm³), far more when it stands on a peg, is tall or has no flat face down."""
    from . import printpose
    pegs = [j.axis for j in joints if j.kind in STANDING and j.male == leaf]
    pose = printpose.best_pose(piece.vertices, piece.faces, printer, pegs,
                               _cut_faces(plan, leaf))
    return (1e18 * (pose.on_peg or not pose.fits) + 1e15 * pose.tall + 1e12 * (not pose.flat)
            + pose.support_mm3)


def _pegs_off_the_bed(plan, connectors, dowel_room, pieces, components, boxes, printer,
                      settings, sites=None):
    """Pegs pointing into the bed of the pose their piece prints best in without them
    (``_print_downs``) push it into a worse pose, or leave it nothing to lie on (a dome's cap,
    whose only flat face is its cut). For each section with such pegs, of the pegs as placed,
    turned round (the peg on the other piece, the socket here) and dowels (a pin sticks out of
    neither; where every site has room for a hole on both sides), the one with which the two
    pieces print best (``_print_cost``) is kept. Turned round, a connector whose site has no
    room for a socket on this side moves to the nearest of the section's sites that has
    (``sites``: positions (s, 3), room on both sides (s,) and component (s,) of every site);
    the other piece must still fit the printer and no new pair of connectors meet. Returns the
    connectors."""
    from dataclasses import replace
    room = {id(j): r for j, r in zip(connectors, dowel_room)}
    downs = _print_downs(plan, pieces, printer)

    def remade(own, others, make):
        """The component's connectors as ``make(joint)`` makes them (turned round, or pins),
        each whose site has no room for a hole on both sides moved to the nearest that has and
        meets no other; None if one cannot be."""
        out = []
        for j in own:
            if room.get(id(j)):
                out.append(make(j))
                continue
            if sites is None:
                return None
            positions, both, owner = sites
            free = np.flatnonzero((owner == j.component) & both)
            if not len(free):
                return None
            free = free[np.argsort(np.linalg.norm(positions[free] - j.position, axis=1))]
            new = make(j)
            axes = np.tile(new.axis, (len(free), 1))
            clear = _clear_sites(positions[free], axes, _Sized(new.scale, new.kind),
                                 others + out, settings)
            if not clear.any():
                return None
            out.append(replace(new, position=positions[free[np.argmax(clear)]]))
        return out

    def meets(joints):
        if len(joints) < 2:
            return 0
        reach, envelope = _reach_and_envelope(np.array([j.scale for j in joints]),
                                              np.array([j.kind for j in joints], object),
                                              settings)
        return len(interfering_pairs(np.array([j.position for j in joints]),
                                     np.array([j.axis for j in joints]), reach, envelope))

    for k in sorted({j.component for j in connectors}):
        own = [j for j in connectors if j.component == k]
        if not _on_the_bed(own, downs) or not all(j.kind == "pentagon" for j in own) \
                or len({j.male for j in own}) != 1:
            continue
        male, female = own[0].male, own[0].female
        others = [j for j in connectors if j.component != k]

        def cost(joints):
            return sum(_print_cost(plan, leaf, pieces[leaf], joints, printer)
                       for leaf in (male, female))

        normal = _normal(plan, components[k].cut)
        makers = {"turned": lambda j: replace(j, male=j.female, female=j.male, axis=-j.axis),
                  "dowel": lambda j: replace(j, kind="dowel", axis=normal,
                                             male=components[k].below,
                                             female=components[k].above)}
        options = [(cost(connectors), connectors, None, own)]
        for name, make in makers.items():
            new = remade(own, others, make)
            if new is None:
                continue
            mapping = {id(j): n for j, n in zip(own, new)}
            joints = [mapping.get(id(j), j) for j in connectors]
            pegs = [j for j in joints if j.kind in STANDING and j.male == female]
            if ((not pegs or _grown_theta(boxes[female], pegs, settings, printer) <= 1)
                    and meets(joints) <= meets(connectors)):
                options.append((cost(joints), joints, name, new))
        best = options[0]
        for option in options[1:]:
            if option[0] < best[0] * (1 - BETTER_FRACTION) - BETTER_MM3:
                best = option
        connectors = best[1]
        for j in best[3]:
            room[id(j)] = True
        if best[2] == "dowel":
            components[k].kind = "dowel"
    return connectors


def _without_interference(connectors, settings):
    """The connectors less any that meets an earlier one (a peg turned into a dowel reaches
    into the other piece too, where the annealing did not look)."""
    if len(connectors) < 2:
        return connectors
    reach, envelope = _reach_and_envelope(np.array([j.scale for j in connectors]),
                                          np.array([j.kind for j in connectors], object),
                                          settings)
    pairs = interfering_pairs(np.array([j.position for j in connectors]),
                              np.array([j.axis for j in connectors]), reach, envelope)
    left = {}
    for j in connectors:
        left[j.component] = left.get(j.component, 0) + 1
    dropped = set()
    for a, b in sorted(map(tuple, pairs)):
        if a in dropped or b in dropped:
            continue
        # Drop the one whose component keeps another connector, if either does.
        drop = a if left[connectors[a].component] > left[connectors[b].component] else b
        dropped.add(drop)
        left[connectors[drop].component] -= 1
    return [j for k, j in enumerate(connectors) if k not in dropped]


def _tips(placed, settings):
    """(k, 12, 3) points around the top of each peg (a circle round its tip) or key (its top
    rectangle's corners, repeated)."""
    from .candidates import plane_axes as axes_of
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    rings = []
    for j in placed:
        r, length = j.scale * settings.radius, j.scale * settings.full_length
        if j.kind == "key":
            along = np.asarray(j.direction, float)
            across = np.cross(j.axis, along)
            corners = [sx * r * along + sy * joints.KEY_HALF_WIDTH * r * across
                       for sx in (-1, 1) for sy in (-1, 1)]
            top = j.position + joints.KEY_REACH * length * j.axis
            rings.append(top + np.array(corners * 3))
            continue
        u, v = axes_of(j.axis)
        rings.append(j.position + length * j.axis
                     + r * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v))
    return np.array(rings)


def _grown(box, joints, settings):
    frame, low, high = box
    projected = _tips(joints, settings).reshape(-1, 3) @ frame.T
    return np.minimum(low, projected.min(axis=0)), np.maximum(high, projected.max(axis=0))


def _grown_theta(box, joints, settings, printer):
    from . import obb
    low, high = _grown(box, joints, settings)
    return int(obb.theta(high - low, printer)[0])


def _overhang(box, joints, settings):
    """How far (mm, summed over the frame's axes) these pegs reach out of the piece's box."""
    low, high = _grown(box, joints, settings)
    return float(np.sum((high - box[2]) + (box[1] - low)))


def _spacing(polygon, radius):
    """Grid spacing for a component's sites: fine enough for a few across a small section, at
    most MAX_SITES over a large one."""
    spacing = min(0.5 * radius, math.sqrt(polygon.area) / 6)
    return max(spacing, math.sqrt(polygon.area / MAX_SITES), 1e-3)


def _inset_samples(polygon, inset, spacing):
    """Points (u, v) of the polygon at least ``inset`` from its boundary: a grid over that inset
    region, plus points along its edges and one inside each of its parts, so that a region
    narrower than the grid still gets sites."""
    region = polygon.buffer(-inset * (1 + 1e-9) - 1e-9)
    parts = polygons_of(region)
    if not parts:
        return np.empty(0), np.empty(0)
    lo_u, lo_v, hi_u, hi_v = region.bounds
    u = np.arange(lo_u + 0.5 * spacing, hi_u, spacing)
    v = np.arange(lo_v + 0.5 * spacing, hi_v, spacing)
    uu, vv = (a.ravel() for a in np.meshgrid(u, v, indexing="ij"))
    inside = shapely.contains_xy(region, uu, vv)
    extra = []
    for part in parts:
        extra.append(np.array(part.representative_point().coords))
        ring = part.exterior
        steps = max(int(ring.length / spacing), 1)
        extra.append(np.array([ring.interpolate(d).coords[0]
                               for d in np.linspace(0, ring.length, steps, endpoint=False)]))
    extra = np.vstack(extra)
    return np.concatenate([uu[inside], extra[:, 0]]), np.concatenate([vv[inside], extra[:, 1]])


def _inscribed_radius(polygon):
    """Radius (mm) of the largest circle inside the polygon."""
    centre = shapely.ops.polylabel(polygon, tolerance=1e-3)
    return float(polygon.boundary.distance(centre))


def _leaf_boxes(pieces, plan):
    """{leaf: (frame (3, 3), low (3,), high (3,))}: each piece's box in the frame the search
    fitted it in; ``pieces``: {leaf: trimesh} (meshcut.cut_pieces)."""
    from . import obb
    boxes = {}
    for leaf, piece in pieces.items():
        frame = plan.print_frames.get(leaf)
        if frame is None:
            frame = obb.minimum_obb_frame(piece.vertices)
        projected = piece.vertices @ np.asarray(frame, float).T
        boxes[leaf] = (np.asarray(frame, float), projected.min(axis=0), projected.max(axis=0))
    return boxes


def _peg_fits(box, points, axis, plane_axes_, radius, length, printer):
    """(s,) whether the piece still fits the printer with a peg of this size standing on each
    point along ``axis``: its tip's circle must not push the piece's box past the printer."""
    from . import obb
    frame, low, high = box
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = radius * (np.cos(angles)[:, None] * plane_axes_[0] + np.sin(angles)[:, None]
                     * plane_axes_[1])                                     # (12, 3)
    tips = points[:, None, :] + length * axis + ring[None]                 # (s, 12, 3)
    projected = tips @ frame.T
    extents = (np.maximum(high, projected.max(axis=1))
               - np.minimum(low, projected.min(axis=1)))
    return obb.theta(extents, printer)[0] == 1


def _leaf_cell(plan, leaf, k):
    """The leaf's cell planes other than cut k (the socket opens onto cut k's face)."""
    return [(plan.cuts[j].normal, plan.cuts[j].offset, s) for j, s in plan.path(leaf) if j != k]


def _depth(field, cell, points):
    """Depth (n,) mm of points in a piece: the distance field less one pitch (it may overstate
    that much), and the exact distance to the piece's other cut planes."""
    depth = field.distance(points) - field.pitch
    for normal, offset, side in cell:
        depth = np.minimum(depth, side * (points @ np.asarray(normal, float) - offset))
    return depth


def interfering_pairs(positions, axes, reach, envelope, plane=None):
    """Pairs (p, 2) of sites whose connectors would overlap: each occupies the capsule around
    its axis from reach[:, 0] to reach[:, 1] (mm along the axis from the base, which it
    includes) with radius ``envelope`` (half a wall included, so two touching envelopes leave
    one wall between). ``plane`` (n,) int, optional: a label per site, such that the sites of
    one label stand on one plane along its normal (one cut's sites): two of them overlap only
    when their bases are nearer than their envelopes together, which needs far fewer
    candidates (24k sites of the bunny: 5.7M candidates without, 3 s)."""
    n = len(positions)
    if n < 2:
        return np.empty((0, 2), int)
    start = positions + reach[:, :1] * axes
    end = positions + reach[:, 1:] * axes
    middle = 0.5 * (start + end)
    half = 0.5 * np.linalg.norm(end - start, axis=1)
    bound = 2 * float((half + envelope).max())
    if plane is None:
        pairs = cKDTree(middle).query_pairs(bound, output_type="ndarray")
    else:
        pairs = _candidate_pairs(positions, axes, middle, np.asarray(plane), bound,
                                 2 * float(envelope.max()))
    if not len(pairs):
        return np.empty((0, 2), int)
    i, j = pairs[:, 0], pairs[:, 1]
    distance = segment_distance(start[i], end[i], start[j], end[j])
    return pairs[distance < envelope[i] + envelope[j]]


def _candidate_pairs(positions, axes, middle, plane, bound, base_bound):
    """Pairs (p, 2), i < j, that may overlap: of one plane, bases within ``base_bound``
    (checked: their axes parallel and their bases on one plane across them, else as below);
    of two planes, capsule middles within ``bound``."""
    groups = [np.flatnonzero(plane == label) for label in np.unique(plane)]
    trees = [cKDTree(middle[g]) for g in groups]
    found = []
    for a, g in enumerate(groups):
        axis = axes[g[0]]
        standing = (np.abs(np.abs(axes[g] @ axis) - 1.0).max() < 1e-9
                    and np.ptp(positions[g] @ axis) < 1e-6 * (1.0 + np.abs(positions[g]).max()))
        local = (cKDTree(positions[g]).query_pairs(base_bound, output_type="ndarray")
                 if standing else trees[a].query_pairs(bound, output_type="ndarray"))
        found.append(g[local])
        for b in range(a + 1, len(groups)):
            near = trees[a].sparse_distance_matrix(trees[b], bound, output_type="ndarray")
            found.append(np.column_stack([g[near["i"]], groups[b][near["j"]]]))
    pairs = np.concatenate(found + [np.empty((0, 2), int)]).astype(int)
    return np.sort(pairs, axis=1)


def segment_distance(p0, p1, q0, q1):
    """Distance (k,) between segments p0-p1 and q0-q1 (k, 3) each."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denominator = a * e - b * b
    tiny = 1e-12
    s = np.where(denominator > tiny, np.clip((b * f - c * e) / np.maximum(denominator, tiny), 0, 1),
                 0.0)
    t = np.where(e > tiny, (b * s + f) / np.maximum(e, tiny), 0.0)
    # Clamp t, then recompute s for the clamped t.
    t_clamped = np.clip(t, 0.0, 1.0)
    s = np.where(t != t_clamped,
                 np.where(a > tiny, np.clip((b * t_clamped - c) / np.maximum(a, tiny), 0, 1), 0.0),
                 s)
    closest = (p0 + s[:, None] * d1) - (q0 + t_clamped[:, None] * d2)
    return np.linalg.norm(closest, axis=1)
