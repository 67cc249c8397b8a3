"""Random CSG solids, chopped (issue 6): a property-based test with hypothesis.

``make_case`` builds a solid from boxes, cylinders, spheres and cones with FreeCAD's Part module:
a primitive of 50–600 mm (0.5–3 × the printer's middle side), sometimes shelled (minus a smaller
copy of itself, wall 1–5 mm, open or closed), then 0–3 of: a union with another primitive, a
pocket (a primitive cut out), a through-hole, a thin fin (1–5 mm); sometimes turned about a
skew axis (a shape Placement, as a moved FreeCAD object has). The printer is 80–300 mm per side,
the connectors glue only ("none") or the default pentagonal pegs. Each case is a readable recipe:
a Python expression over the helpers in RECIPE_NAMESPACE (``build``), so a failure is reproduced
with ``.venv/bin/python tools/fuzz.py --replay RECIPE --printer XxYxZ --connector KIND``.

``check_case`` chops one case (document.chop_selected, fast search settings: beam 1, 25 normals,
plane spacing max(10, size/15), one worker) and checks:
- every piece is a valid closed solid (export.piece_valid) that fits the printer in its
  PrintRotation (test_cad.independent_fit) and says so (FitsPrinter);
- every piece (and dowel pin) lies inside the input, and no two overlap (common volume, and
  volume outside the input, < 1e-6 × the input's volume; the common on fine tessellations,
  ``overlaps``);
- glue only: the pieces' volumes add up to the input's; pentagon connectors: to
  export.expected_volume, with no ConnectorIssues (relative error ≤ 1e-4 by OCC's volume or a
  fine tessellation: shapes.volumes_add_up);
- with connectors the chop may refuse with a SearchError whose cuts were rejected by the
  connector objective (no room for a connector: thin walls), an explained refusal; any other
  exception is a failure.

Here hypothesis draws the choices (``cases``), $CHOPPER_FUZZ_EXAMPLES of them (default 6),
derandomized, so CI stays around a minute; $CHOPPER_FUZZ_SHRINK=1 lets it shrink a failure (each
step is a chop: minutes). tools/fuzz.py (``make fuzz``) runs the same generator from a seeded
random.Random, hundreds of independent examples, and reports every failure."""

import itertools
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from hypothesis import HealthCheck, Phase, assume, given, note, settings
from hypothesis import strategies as st

from test_cad import independent_fit

MAX_THETA = 8                   # skip solids whose box needs more printer volumes (fuzz.py: 12)
OVERLAP = 1e-6                  # pairwise common volume allowed, × the source's volume
VOLUME_RTOL = 1e-4              # relative error allowed on the pieces' total volume
CONNECTOR_KINDS = ("none", "pentagon")


# --- the recipe language: what a case's recipe string is evaluated with ---------------------

def _v(point):
    import FreeCAD as App
    return App.Vector(*(float(c) for c in point))


_AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


def box(x, y, z, at=(0, 0, 0)):
    """A box x × y × z with its minimum corner at ``at``."""
    import Part
    return Part.makeBox(x, y, z, _v(at))


def cyl(r, h, at=(0, 0, 0), axis="z"):
    """A cylinder of radius r, its base centred at ``at``, reaching h along ``axis``."""
    import Part
    return Part.makeCylinder(r, h, _v(at), _v(_AXES[axis]))


def cone(r1, r2, h, at=(0, 0, 0), axis="z"):
    """A (truncated) cone: radius r1 at ``at``, r2 at h along ``axis``."""
    import Part
    return Part.makeCone(r1, r2, h, _v(at), _v(_AXES[axis]))


def ball(r, at=(0, 0, 0)):
    import Part
    return Part.makeSphere(r, _v(at))


def union(first, *others):
    return first.fuse(list(others)) if len(others) > 1 else first.fuse(others[0])


def minus(first, *others):
    return first.cut(list(others)) if len(others) > 1 else first.cut(others[0])


def turn(shape, axis, degrees):
    """The shape turned about the origin by ``degrees`` around ``axis`` (x, y, z)."""
    turned = shape.copy()
    turned.rotate(_v((0, 0, 0)), _v(axis), float(degrees))
    return turned


RECIPE_NAMESPACE = {"box": box, "cyl": cyl, "cone": cone, "ball": ball, "union": union,
                    "minus": minus, "turn": turn}


def build(recipe):
    """The Part.Shape a recipe describes."""
    return eval(recipe, dict(RECIPE_NAMESPACE))    # noqa: S307  (our own recipes)


# --- the strategy ------------------------------------------------------------------------------

@dataclass
class Case:
    recipe: str                 # a Python expression over RECIPE_NAMESPACE
    printer: tuple              # (x, y, z) mm
    kind: str                   # connector kind: "none" or "pentagon"
    features: list = field(default_factory=list, compare=False)   # what went in, for the report

    def command(self):
        printer = "x".join(f"{p:g}" for p in self.printer)
        return (f".venv/bin/python tools/fuzz.py --replay \"{self.recipe}\" --printer {printer} "
                f"--connector {self.kind}")

    def __repr__(self):
        return (f"Case(printer={self.printer}, connectors={self.kind!r}, "
                f"features={self.features}, recipe={self.recipe!r})")


def _num(value):
    return f"{round(float(value), 1):g}"


def _pt(point):
    return "(" + ", ".join(_num(c) for c in point) + ")"


@dataclass
class Prim:
    """A primitive before it becomes recipe text: its kind, sizes, and where it sits."""
    kind: str                   # box | cyl | cone | ball
    size: tuple                 # box (x, y, z); cyl (r, h); cone (r1, r2, h); ball (r,)
    at: tuple = (0.0, 0.0, 0.0)
    axis: str = "z"

    def __post_init__(self):    # to the 0.1 mm the recipe text holds
        self.size = tuple(round(float(v), 1) for v in self.size)
        self.at = tuple(round(float(v), 1) for v in self.at)

    def text(self):
        s = [_num(v) for v in self.size]
        if self.kind == "box":
            return f"box({', '.join(s)}, {_pt(self.at)})"
        if self.kind == "ball":
            return f"ball({s[0]}, {_pt(self.at)})"
        return f"{self.kind}({', '.join(s)}, {_pt(self.at)}, '{self.axis}')"

    def bounds(self):
        """(low (3,), high (3,)) of its box."""
        at = np.array(self.at, float)
        if self.kind == "box":
            return at, at + np.array(self.size, float)
        if self.kind == "ball":
            r = self.size[0]
            return at - r, at + r
        r = max(self.size[:-1])
        h = self.size[-1]
        a = "xyz".index(self.axis)
        low, high = at - r, at + r
        low[a], high[a] = at[a], at[a] + h
        return low, high


class HypothesisPick:
    """The choices a case is made of, drawn by hypothesis (they shrink)."""

    def __init__(self, draw):
        self.draw = draw

    def real(self, low, high):
        return self.draw(st.floats(low, high, allow_nan=False, allow_infinity=False))

    def integer(self, low, high):
        return self.draw(st.integers(low, high))

    def choice(self, options):
        return self.draw(st.sampled_from(options))

    def boolean(self):
        return self.draw(st.booleans())

    def shuffled(self, items):
        return list(self.draw(st.permutations(items)))


class RandomPick:
    """The same choices from a seeded random.Random: every draw independent (tools/fuzz.py;
    hypothesis's own engine keeps mutating its last examples, which a slow test cannot afford)."""

    def __init__(self, rng):
        self.rng = rng

    def real(self, low, high):
        return self.rng.uniform(low, high)

    def integer(self, low, high):
        return self.rng.randint(low, high)

    def choice(self, options):
        return self.rng.choice(list(options))

    def boolean(self):
        return self.rng.random() < 0.5

    def shuffled(self, items):
        items = list(items)
        self.rng.shuffle(items)
        return items


def primitive(pick, size, kinds=("box", "cyl", "cone", "ball")):
    """A primitive whose largest extent is about ``size`` mm, with its origin at 0."""
    kind = pick.choice(kinds)
    axis = pick.choice("xyz")
    if kind == "box":
        dims = pick.shuffled([size, pick.real(0.15, 1.0) * size, pick.real(0.15, 1.0) * size])
        return Prim("box", tuple(max(d, 2.0) for d in dims))
    if kind == "ball":
        return Prim("ball", (size / 2,))
    r = max(pick.real(0.15, 0.5) * size, 2.0)
    h = max(pick.real(0.3, 1.0) * size, 2.0)
    if kind == "cyl":
        return Prim("cyl", (r, h), axis=axis)
    r2 = round(r * pick.choice((0.0, 0.2, 0.5, 0.8)), 1)
    return Prim("cone", (r, r2, h), axis=axis)


def _shell(base, wall, open_):
    """The recipe text of ``base`` minus a smaller copy of itself with walls ``wall`` mm thick;
    ``open_`` leaves one end open. None when the base is too small for that wall."""
    w = wall
    at = np.array(base.at, float)
    if base.kind == "box":
        x, y, z = base.size
        if min(x, y, z) < 2 * w + 2:
            return None
        inner = Prim("box", (x - 2 * w, y - 2 * w, (z + w) if open_ else (z - 2 * w)), tuple(at + w))
        return f"minus({base.text()}, {inner.text()})"
    if base.kind == "ball":
        r = base.size[0]
        if r < w + 2:
            return None
        inner = Prim("ball", (r - w,), base.at)
        if not open_:
            return f"minus({base.text()}, {inner.text()})"
        mouth = Prim("cyl", (round(0.5 * r, 1), r + 5), base.at)
        return f"minus({base.text()}, {inner.text()}, {mouth.text()})"
    a = np.array(_AXES[base.axis], float)
    if base.kind == "cyl":
        r, h = base.size
        if r < w + 2 or h < 2 * w + 2:
            return None
        inner = Prim("cyl", (r - w, h if open_ else h - 2 * w), tuple(at + w * a), base.axis)
        return f"minus({base.text()}, {inner.text()})"
    r1, r2, h = base.size                      # cone: radius r(t) = r1 + (r2 - r1) t / h
    inset = w * math.hypot(h, r1 - r2) / h     # radial inset that leaves a wall w thick
    if h < 2 * w + 2:
        return None
    top = h + w if open_ else h - w
    radius = lambda t: r1 + (r2 - r1) * t / h - inset   # noqa: E731
    if radius(w) < 2:
        return None
    if radius(top) < 0:                        # the inner cone closes before the top
        if open_:
            return None
        top = w + radius(w) * (top - w) / (radius(w) - radius(top))
    inner = Prim("cone", (radius(w), max(radius(top), 0.0), top - w), tuple(at + w * a), base.axis)
    return f"minus({base.text()}, {inner.text()})"


TURN_AXES = [a for a in itertools.product(range(-3, 4), repeat=3) if any(a)]


def make_case(pick):
    """A Case from a ``pick`` (HypothesisPick or RandomPick): a random CSG solid, a printer and a
    connector kind (see the module docstring). The one generator of both the test and
    tools/fuzz.py."""
    printer = tuple(float(pick.integer(80, 300)) for _ in range(3))
    # Overall size against the printer's middle side, so that most solids need cutting.
    # (hypothesis's simplest choices, all zero, give a plain box three printers long)
    size = int(np.clip((3.0 - pick.real(0.0, 2.5)) * sorted(printer)[1], 50, 600))
    kind = pick.choice(CONNECTOR_KINDS)
    base = primitive(pick, size)
    features = [base.kind]
    text = base.text()
    if pick.integer(0, 2) == 2:
        wall = round(pick.real(1.0, 5.0), 1)
        open_ = pick.boolean()
        shelled = _shell(base, wall, open_)
        if shelled is not None:
            text = shelled
            features.append(f"{'open' if open_ else 'closed'} shell {wall:g} mm")
    low, high = base.bounds()
    extent = high - low

    def inside(spread=1.0):
        """A point in the base's box (its middle part for spread < 1)."""
        f = [pick.real(0.5 - spread / 2, 0.5 + spread / 2) for _ in range(3)]
        return low + np.array(f) * extent

    for _ in range(pick.integer(0, 3)):
        what = pick.choice(("union", "pocket", "hole", "fin"))
        if what in ("union", "pocket"):
            scale = (0.15, 0.7) if what == "union" else (0.1, 0.5)
            other = primitive(pick, max(4.0, pick.real(*scale) * size))
            olow, ohigh = other.bounds()
            centre = inside(0.8 if what == "union" else 0.6)
            other = Prim(other.kind, other.size, tuple(np.array(other.at) + centre
                                                      - (olow + ohigh) / 2), other.axis)
            text = f"{'union' if what == 'union' else 'minus'}({text}, {other.text()})"
            features.append(f"{what} {other.kind}")
        elif what == "hole":
            a = pick.choice("xyz")
            i = "xyz".index(a)
            others = [k for k in range(3) if k != i]
            r = round(max(1.5, pick.real(0.02, 0.15) * min(extent[k] for k in others)), 1)
            at = inside(0.7)
            at[i] = low[i] - 10
            hole = Prim("cyl", (r, extent[i] + 20), tuple(at), a)
            text = f"minus({text}, {hole.text()})"
            features.append(f"through-hole r {r:g} along {a}")
        else:
            t = round(pick.real(1.0, 5.0), 1)
            thin, out, across = pick.shuffled(range(3))
            dims = [0.0, 0.0, 0.0]
            dims[thin] = t
            dims[out] = extent[out] / 2 + pick.real(0.1, 0.5) * size
            dims[across] = max(5.0, pick.real(0.2, 0.8) * extent[across])
            start = inside(0.6)
            start[out] = low[out] + extent[out] / 2
            if pick.boolean():                 # protrude through the low side instead
                start[out] -= dims[out]
            start[thin] -= t / 2
            start[across] -= dims[across] / 2
            text = f"union({text}, {Prim('box', tuple(dims), tuple(start)).text()})"
            features.append(f"fin {t:g} mm")
    if pick.integer(0, 2) == 2:
        axis = pick.choice(TURN_AXES)
        degrees = pick.integer(5, 85)
        text = f"turn({text}, {axis}, {degrees})"
        features.append(f"turned {degrees}°")
    return Case(text, printer, kind, features)


@st.composite
def cases(draw):
    """The hypothesis strategy: make_case with hypothesis's choices."""
    return make_case(HypothesisPick(draw))


def random_case(seed, number):
    """Example ``number`` of a run with ``seed``, independent of every other one."""
    import random
    return make_case(RandomPick(random.Random(f"chopper-fuzz:{seed}:{number}")))


# --- one case: prepare, chop, check ----------------------------------------------------------

def theta(shape, printer):
    """Printer volumes the shape's axis-aligned box needs (best assignment of printer axes)."""
    box = shape.BoundBox
    extents = (box.XLength, box.YLength, box.ZLength)
    return min(math.prod(math.ceil(e / p - 1e-9) for e, p in zip(extents, perm))
               for perm in itertools.permutations(printer))


def prepared(case):
    """The case's solid, or None when it is no input for the chop (invalid, no volume, or too
    many printer volumes for a short example)."""
    try:
        shape = build(case.recipe)
    except Exception:          # an OCC boolean that fails is no input to chop
        return None
    if shape.isNull() or not shape.Solids or not shape.isValid() or shape.Volume <= 1.0:
        return None
    if not all(s.isClosed() and s.Volume > 0 for s in shape.Solids):
        return None
    if theta(shape, case.printer) > MAX_THETA:
        return None
    return shape


def fast_settings(joints, printer, size):
    from ChopperWorkbench.cad import document
    search = document.default_settings(joints, printer)
    search.beam_width = 1
    search.plane_spacing = max(10.0, size / 15)
    search.normal_count = 25
    search.workers = 1
    return search


def explained_refusal(error, kind):
    """A refusal the chop may legitimately give: with connectors, a SearchError saying a connector
    does not fit (every cut rejected by the connector objective: thin walls)."""
    from ChopperWorkbench.core.search import SearchError
    return kind != "none" and isinstance(error, SearchError) and "by connector" in str(error)


@dataclass
class Outcome:
    status: str                 # "chopped" | "refused"
    pieces: int = 0
    connectors: int = 0
    seconds: float = 0.0
    detail: str = ""


class InvariantError(AssertionError):
    """The chop finished but broke an invariant; the message lists every one broken."""


def _extents(piece):
    """The piece's claimed PrintExtents and those of a 0.01 mm tessellation in PrintRotation."""
    from ChopperWorkbench.cad import features, shapes
    vertices, _ = shapes.tessellate(piece.Shape, 0.01)
    turned = vertices @ features.Piece.print_rotation(piece).T
    measured = np.ptp(turned, axis=0)
    return (f"PrintExtents {tuple(round(e, 2) for e in piece.PrintExtents)}, "
            f"tessellated {tuple(round(float(e), 2) for e in measured)}")


def overlaps(solids, allowed):
    """[(name, name, mm³)] of the pairs of named solids whose common volume reaches ``allowed``:
    manifold3d's exact booleans on MeshPart tessellations of 0.02 mm (OCC's common of every pair
    of a 59-piece chop ran past 600 s: fuzz example 263), OCC's common where a tessellation is no
    closed manifold. The tessellations add no overlap: pieces meet on cut planes, and a piece's
    triangles, their corners on its surface, stay on its side of each; a peg keeps its
    clearance in its socket (planar faces, exact)."""
    import manifold3d
    import MeshPart
    import trimesh
    bodies = []
    for name, solid in solids:
        mesh = MeshPart.meshFromShape(Shape=solid.copy(), LinearDeflection=0.02,
                                      AngularDeflection=0.1, Relative=False)
        points, facets = mesh.Topology
        merged = trimesh.Trimesh(np.array([tuple(p) for p in points], float).reshape(-1, 3),
                                 np.array(facets, np.int64).reshape(-1, 3))   # faces share points
        try:
            body = manifold3d.Manifold(manifold3d.Mesh64(
                vert_properties=np.array(merged.vertices, np.float64, order="C"),
                tri_verts=np.array(merged.faces, np.uint64, order="C")))
        except manifold3d.ManifoldError:        # a crack between two faces' meshes
            body = None
        bodies.append((name, solid, body))
    found = []
    for (name_a, a, mesh_a), (name_b, b, mesh_b) in itertools.combinations(bodies, 2):
        if not a.BoundBox.intersect(b.BoundBox):
            continue
        if mesh_a is not None and mesh_b is not None:
            common = (mesh_a ^ mesh_b).volume()
        else:
            common = a.common(b).Volume
        if common >= allowed:
            found.append((name_a, name_b, common))
    return found


def check_case(App, case, shape):
    """Chop ``shape`` (``prepared(case)``) and check the invariants: each of its separate solids
    on its own, as the command line does (a document object must be one solid). Returns an
    Outcome; raises InvariantError for a broken invariant, or the chop's own exception when it
    failed other than by an explained refusal."""
    outcomes = [_check_solid(App, case, solid) for solid in shape.Solids]
    refused = [o for o in outcomes if o.status == "refused"]
    return Outcome("refused" if refused else "chopped", sum(o.pieces for o in outcomes),
                   sum(o.connectors for o in outcomes), sum(o.seconds for o in outcomes),
                   "; ".join(o.detail for o in refused))


def _check_solid(App, case, shape):
    from ChopperWorkbench.cad import document, export, shapes
    from ChopperWorkbench.core.connectors import ConnectorSettings
    joints = ConnectorSettings(kind=case.kind)
    box = shape.BoundBox
    search = fast_settings(joints, case.printer, max(box.XLength, box.YLength, box.ZLength))
    doc = App.newDocument("Fuzz")
    started = time.perf_counter()
    try:
        source = doc.addObject("Part::Feature", "Source")
        source.Shape = shape
        doc.recompute()
        try:
            chop = document.chop_selected(doc, source, search, joints=joints)
        except Exception as error:
            if explained_refusal(error, case.kind):
                return Outcome("refused", seconds=time.perf_counter() - started,
                               detail=f"{type(error).__name__}: {error}")
            raise
        seconds = time.perf_counter() - started
        pieces = document.pieces_of(chop)
        joined = document.connectors_of(chop)
        pins = [c for c in joined if c.Type == "Dowel"]
        problems = []
        if not pieces:
            problems.append("the chop made no pieces")
        for piece in pieces:
            if not export.piece_valid(piece):
                problems.append(f"{piece.Label} is not a valid closed solid")
                continue
            if not independent_fit(piece, case.printer):
                problems.append(f"{piece.Label} does not fit the printer in its PrintRotation: "
                                f"{_extents(piece)}, FitsPrinter={piece.FitsPrinter}")
            elif not piece.FitsPrinter:
                problems.append(f"{piece.Label} has FitsPrinter False, yet fits in its "
                                f"PrintRotation: {_extents(piece)}")
            if piece.ConnectorIssues:
                problems.append(f"{piece.Label} ConnectorIssues: {list(piece.ConnectorIssues)}")
        for pin in pins:
            if not (pin.Shape.isValid() and pin.Shape.Solids):
                problems.append(f"{pin.Label} (dowel pin) is not a valid solid")
        source_volume = shape.Volume
        solids = [(p.Label, p.Shape) for p in pieces + pins if p.Shape.Solids]
        for name, solid in solids:           # pegs and pins sit in the mating piece's material
            outside = solid.cut(shape).Volume
            if outside >= OVERLAP * source_volume:
                problems.append(f"{name} is not where the input is: {outside:.4g} of its "
                                f"{solid.Volume:.4g} mm³ lie outside the input")
        for name_a, name_b, common in overlaps(solids, OVERLAP * source_volume):
            problems.append(f"{name_a} and {name_b} overlap by {common:.4g} mm³")
        # by OCC's Shape.Volume or, where those do not add up, by a fine tessellation: each is
        # off on some shapes, real material loss shows in both (shapes.precise_volume)
        change = export.volume_change(chop)          # what the connectors and labels change
        balance = shapes.shapes_add_up([p.Shape for p in pieces if p.Shape.Solids], shape,
                                       VOLUME_RTOL, change)
        if not balance.ok:
            problems.append(f"the pieces hold {sum(balance.parts):.7g} mm³, they should hold "
                            f"{balance.whole + change:.7g} mm³: relative error "
                            f"{balance.error:.2g} by either measurement")
        if problems:
            raise InvariantError(f"{len(pieces)} pieces, {len(joined)} connectors: "
                                 + "; ".join(problems))
        return Outcome("chopped", len(pieces), len(joined), seconds)
    finally:
        App.closeDocument(doc.Name)


# --- the CI-bounded test -----------------------------------------------------------------------

EXAMPLES = int(os.environ.get("CHOPPER_FUZZ_EXAMPLES", "6"))
PHASES = ((Phase.explicit, Phase.generate, Phase.shrink)
          if os.environ.get("CHOPPER_FUZZ_SHRINK") == "1" else (Phase.explicit, Phase.generate))


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None, phases=PHASES,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=cases())
def test_random_solids_chop_into_valid_fitting_pieces(App, case):
    note(f"recipe: {case.recipe}\nprinter: {case.printer}, connectors: {case.kind}\n"
         f"reproduce: {case.command()}")
    shape = prepared(case)
    assume(shape is not None)
    check_case(App, case, shape)


def test_recipes_build_what_they_say(App):
    """The recipe helpers: a hollow box with a through-hole has the volume its numbers give."""
    shape = build("minus(box(40, 30, 20), box(36, 26, 16, (2, 2, 2)), cyl(3, 40, (20, 15, -10), 'z'))")
    assert shape.isValid()
    wall = 40 * 30 * 20 - 36 * 26 * 16
    assert abs(shape.Volume - (wall - 2 * 2 * math.pi * 9)) < 1e-6 * wall
    assert theta(shape, (20.0, 30.0, 40.0)) == 1 and theta(shape, (15.0, 15.0, 15.0)) == 12
