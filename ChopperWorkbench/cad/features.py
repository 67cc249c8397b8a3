"""Document features (Part::FeaturePython / App::FeaturePython proxies).

Documents store these classes by module path: ``ChopperWorkbench.cad.features.<Class>``. Never
rename this module or the classes; if one must move, leave an alias here.

Dependencies point one way so that FreeCAD sees no cycle: Piece → CutPlane → Chop → Source,
Piece → Connector → CutPlane, Piece → Chop; a Connector's links to its two pieces are hidden links
(outside the dependency graph), and its sizes follow the Chop's through expressions. The tree
nesting under the Chop is drawn by its view provider (claimChildren)."""

import json
from collections import OrderedDict

import numpy as np

import FreeCAD as App
import Part

from ..core import joints as core_joints, printpose
from . import joints, shapes, views

Z = App.Vector(0, 0, 1)
# Joined pieces (with their connectors) each piece keeps for undo, redo and edits back
JOINED_KEPT = 4

# lupdate finds the property tooltips by this name; FreeCAD's property editor translates them in
# the "App::Property" context. Without the GUI's Qt (a plain-Python import) it is the identity.
QT_TRANSLATE_NOOP = getattr(getattr(App, "Qt", None), "QT_TRANSLATE_NOOP",
                            lambda context, text: text)

# Editor modes of the PROPERTIES table beside FreeCAD's own (0 editable, 1 read-only, 2 hidden):
# settings that no recompute reads, so that changing one must not touch the object (status
# Output) and recompute every piece to no effect.
SEARCH_ONLY = "search only"        # read by the search alone: read-only, set in the Chop panel
ON_PLACEMENT = "on placement"      # read by Place connectors alone: editable
NOTES = {
    SEARCH_ONLY: QT_TRANSLATE_NOOP("App::Property", "Used by the search only: set it in the Chop "
                                   "panel (double-click the Chop) and run the chop again"),
    ON_PLACEMENT: QT_TRANSLATE_NOOP("App::Property", "Takes effect when the connectors are "
                                    "placed again (Chopper > Place connectors)"),
}


class Proxy:
    """Common proxy behaviour: JSON-only state (0.20 pickles via __getstate__, 1.x via dumps),
    and properties declared in one table so documents from older versions get new ones on
    restore."""

    TYPE = ""
    # [(type, name, group, tooltip, default or None, editor mode: 0, 1, 2, SEARCH_ONLY or
    #   ON_PLACEMENT)]
    PROPERTIES = ()

    def __init__(self, obj):
        obj.Proxy = self
        self.ensure_properties(obj)

    def ensure_properties(self, obj):
        """Add the properties a document lacks, and give every one its mode and tooltip (also
        those of a document written by an older version)."""
        for kind, name, group, tip, default, mode in self.PROPERTIES:
            if mode in NOTES:
                tip = f"{tip}\n{NOTES[mode]}"
            if name in obj.PropertiesList and obj.getTypeIdOfProperty(name) != kind:
                self._retype(obj, kind, name, group, tip)
            elif name not in obj.PropertiesList:
                obj.addProperty(kind, name, group, tip)
                if default is not None:
                    setattr(obj, name, default)
            else:
                obj.setDocumentationOfProperty(name, tip)
            obj.setEditorMode(name, 1 if mode == SEARCH_ONLY else 0 if mode in NOTES else mode)
            if mode in NOTES:
                obj.setPropertyStatus(name, "Output")    # an edit touches nothing

    @staticmethod
    def _retype(obj, kind, name, group, tip):
        """Give a property of an older document its new type, keeping its value (a Source
        link became global, to reach into an App::Part)."""
        value = getattr(obj, name)
        obj.removeProperty(name)
        obj.addProperty(kind, name, group, tip)
        setattr(obj, name, value)

    @staticmethod
    def ensure_enumeration(obj, name, values):
        """Give an enumeration its values, keeping the one chosen (a document from an older
        version may have fewer)."""
        current = obj.getEnumerationsOfProperty(name)
        if current != values:
            chosen = getattr(obj, name) if current else None
            setattr(obj, name, values)
            if chosen in values:
                setattr(obj, name, chosen)

    def onDocumentRestored(self, obj):
        self.ensure_properties(obj)
        # A document written headless (the command line) has no view providers saved: give the
        # objects theirs when it is opened in the GUI.
        if App.GuiUp and obj.ViewObject is not None and obj.ViewObject.Proxy is None:
            views.attach(obj)

    def dumps(self):
        return {"type": self.TYPE}

    def loads(self, state):
        return None

    __getstate__ = dumps
    __setstate__ = loads


class Chop(Proxy):
    """The settings and search result of one chop of one source object."""
    TYPE = "Chopper::Chop"
    PROPERTIES = (
        # global links: the source may sit in an App::Part or a Body, the Chop beside them
        ("App::PropertyLinkGlobal", "Source", "Chop", QT_TRANSLATE_NOOP("App::Property", "The object that was chopped (never modified)"), None, 0),
        ("App::PropertyLength", "PrinterX", "Printer", QT_TRANSLATE_NOOP("App::Property", "Build volume, X"), 200.0, 0),
        ("App::PropertyLength", "PrinterY", "Printer", QT_TRANSLATE_NOOP("App::Property", "Build volume, Y"), 200.0, 0),
        ("App::PropertyLength", "PrinterZ", "Printer", QT_TRANSLATE_NOOP("App::Property", "Build volume, Z"), 200.0, 0),
        ("App::PropertyAngle", "OverhangAngle", "Printer", QT_TRANSLATE_NOOP("App::Property", "Faces leaning out more than this from vertical need support: the search prefers pieces that need little, and each piece is laid on the bed where it needs least (PrusaSlicer's stock profiles support what leans past 40°)"), printpose.OVERHANG_DEG, 0),
        ("App::PropertyInteger", "BeamWidth", "Search", QT_TRANSLATE_NOOP("App::Property", "Trees kept at each step of the beam search"), 4, SEARCH_ONLY),
        ("App::PropertyLength", "PlaneSpacing", "Search", QT_TRANSLATE_NOOP("App::Property", "Distance between candidate cut offsets"), 5.0, SEARCH_ONLY),
        ("App::PropertyFloat", "TimeLimit", "Search", QT_TRANSLATE_NOOP("App::Property", "Seconds of beam search before its best tree is finished greedily and the better of it and the quick first plan is kept (0: no limit)"), 0.0, SEARCH_ONLY),
        ("App::PropertyString", "SearchStopped", "Search", QT_TRANSLATE_NOOP("App::Property", "Why the search was cut short ('time limit', 'asked'), or empty"), "", 1),
        ("App::PropertyFloat", "WeightPart", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_part: number of parts"), 1.0, SEARCH_ONLY),
        ("App::PropertyFloat", "WeightUtil", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_util: printer utilization"), 0.05, SEARCH_ONLY),
        ("App::PropertyFloat", "WeightConnector", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_connector: room for connectors"), 1.0, SEARCH_ONLY),
        ("App::PropertyFloat", "WeightFragility", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_fragility: no thin fins (0 turns it off)"), 1.0, SEARCH_ONLY),
        ("App::PropertyFloat", "WeightSeam", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_seam: seams in hidden places"), 0.1, SEARCH_ONLY),
        ("App::PropertyFloat", "WeightSymmetry", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_symmetry: cuts that respect the model's symmetry"), 0.25, SEARCH_ONLY),
        ("App::PropertyFloat", "WeightStructure", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_structure: no cuts through stressed sections (needs Upright)"), 1.0, SEARCH_ONLY),
        ("App::PropertyFloat", "WeightSupport", "Objectives", QT_TRANSLATE_NOOP("App::Property", "α_support: pieces that print with little support (support as much as an average piece's volume costs this many parts)"), 2.0, SEARCH_ONLY),
        ("App::PropertyVector", "Upright", "Objectives", QT_TRANSLATE_NOOP("App::Property", "Up direction as printed and used; (0,0,0): no structural analysis"), None, SEARCH_ONLY),
        ("App::PropertyLinkSubListGlobal", "AvoidSeams", "Objectives", QT_TRANSLATE_NOOP("App::Property", "Faces of the source where seams should not run"), None, SEARCH_ONLY),
        ("App::PropertyLinkSubListGlobal", "PreferSeams", "Objectives", QT_TRANSLATE_NOOP("App::Property", "Faces of the source where seams may run"), None, SEARCH_ONLY),
        ("App::PropertyEnumeration", "ConnectorType", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Joints on the cut faces"), None, ON_PLACEMENT),
        ("App::PropertyLength", "Circumradius", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Preferred connector circumradius (thin sections get smaller ones)"), 5.0, 0),
        ("App::PropertyLength", "MinCircumradius", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Smallest circumradius a thin section may take"), 2.0, ON_PLACEMENT),
        ("App::PropertyLength", "ConnectorLength", "Connectors", QT_TRANSLATE_NOOP("App::Property", "How far a connector reaches into the mating piece"), 10.0, 0),
        ("App::PropertyLength", "Clearance", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Gap between peg and socket walls (per side)"), 0.2, 0),
        ("App::PropertyLength", "DepthClearance", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Gap at the bottom of a socket"), 0.3, 0),
        ("App::PropertyLength", "TipChamfer", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Chamfer on a peg's tip"), 0.4, 0),
        ("App::PropertyLength", "MinWall", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Material required around every socket"), 1.2, 0),
        ("App::PropertyInteger", "Seed", "Connectors", QT_TRANSLATE_NOOP("App::Property", "Seed of the connector placement (annealing)"), 0, ON_PLACEMENT),
        ("App::PropertyBool", "Labels", "Labels", QT_TRANSLATE_NOOP("App::Property", "Deboss each piece's number, and the number of the piece it joins (7→3), into its cut faces, clear of connectors and edges by MinWall"), True, 0),
        ("App::PropertyLength", "LabelHeight", "Labels", QT_TRANSLATE_NOOP("App::Property", "Largest text height; a smaller face gets smaller text, down to 5 mm, else none (see each piece's LabelNotes)"), 12.0, 0),
        ("App::PropertyLength", "LabelDepth", "Labels", QT_TRANSLATE_NOOP("App::Property", "How deep the labels are debossed"), 0.6, 0),
        ("App::PropertyLength", "BooleanFuzz", "Result", QT_TRANSLATE_NOOP("App::Property", "Fuzzy value of the booleans that cut the pieces: 0 (exact) unless OCC's check of the source flags it (shapes.boolean_fuzz)"), 0.0, 1),
        ("App::PropertyString", "Plan", "Result", QT_TRANSLATE_NOOP("App::Property", "The search's plan (JSON)"), None, 1),
        ("App::PropertyString", "Sections", "Result", QT_TRANSLATE_NOOP("App::Property", "Cross-section components and why any has no connector (JSON)"), None, 1),
    )
    CONNECTOR_TYPES = ["Auto", "Pentagon", "Key", "Dowel", "None"]

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        self.ensure_enumeration(obj, "ConnectorType", self.CONNECTOR_TYPES)

    def execute(self, obj):
        pass  # the search runs from a command, not on recompute: it would change the tree itself

    @staticmethod
    def printer(obj):
        return np.array([obj.PrinterX.Value, obj.PrinterY.Value, obj.PrinterZ.Value])

    @staticmethod
    def overhang(obj):
        """Degrees from vertical past which a face needs support."""
        return float(obj.OverhangAngle.Value)

    WEIGHTS = {"part": "WeightPart", "util": "WeightUtil", "connector": "WeightConnector",
               "fragility": "WeightFragility", "seam": "WeightSeam",
               "symmetry": "WeightSymmetry", "structure": "WeightStructure",
               "support": "WeightSupport"}


class CutPlane(Proxy):
    """One cut of the BSP: the plane through Placement.Base normal to the placement's Z axis.
    Moving it and recomputing re-cuts the pieces on either side."""
    TYPE = "Chopper::CutPlane"
    PROPERTIES = (
        ("App::PropertyLink", "Chop", "Cut", QT_TRANSLATE_NOOP("App::Property", "The chop this plane belongs to"), None, 1),
        ("App::PropertyInteger", "Splits", "Cut", QT_TRANSLATE_NOOP("App::Property", "Number of the part (in the plan) this plane splits"), 0, 1),
        ("App::PropertyLength", "Size", "Cut", QT_TRANSLATE_NOOP("App::Property", "Side of the square drawn for the plane"), 100.0, 0),
    )

    def execute(self, obj):
        size = obj.Size.Value
        face = Part.makePlane(size, size, App.Vector(-size / 2, -size / 2, 0))
        face.Placement = obj.Placement
        obj.Shape = face

    @staticmethod
    def plane(obj):
        """(normal (3,), offset mm) of the plane n·x = offset."""
        n = obj.Placement.Rotation.multVec(Z)
        return (n.x, n.y, n.z), float(n.dot(obj.Placement.Base))


class Piece(Proxy):
    """One printable part: the Chop's source solid intersected with its BSP cell (OCC)."""
    TYPE = "Chopper::Piece"
    PROPERTIES = (
        ("App::PropertyLink", "Chop", "Piece", QT_TRANSLATE_NOOP("App::Property", "The chop this piece belongs to"), None, 1),
        ("App::PropertyLinkList", "Cuts", "Piece", QT_TRANSLATE_NOOP("App::Property", "Cut planes bounding this piece, root first"), None, 1),
        ("App::PropertyIntegerList", "Sides", "Piece", QT_TRANSLATE_NOOP("App::Property", "Per cut: -1 keeps n·x ≤ d, +1 keeps n·x ≥ d"), None, 1),
        ("App::PropertyFloatList", "SearchFrame", "Piece", QT_TRANSLATE_NOOP("App::Property", "Box axes the search fitted the piece in (9 numbers)"), None, 2),
        ("App::PropertyBool", "FitsPrinter", "Print", QT_TRANSLATE_NOOP("App::Property", "The piece fits the printer in PrintRotation"), False, 1),
        ("App::PropertyVector", "PrintExtents", "Print", QT_TRANSLATE_NOOP("App::Property", "Extents (mm) on the printer in PrintRotation"), None, 1),
        ("App::PropertyRotation", "PrintRotation", "Print", QT_TRANSLATE_NOOP("App::Property", "Rotation that lays the piece on the printer"), None, 1),
        ("App::PropertyLinkList", "Connectors", "Piece", QT_TRANSLATE_NOOP("App::Property", "Connectors whose peg, socket or hole this piece carries"), None, 1),
        ("App::PropertyStringList", "ConnectorIssues", "Piece", QT_TRANSLATE_NOOP("App::Property", "Connectors that break MinWall on this piece (empty: all good)"), None, 1),
        ("App::PropertyStringList", "LabelNotes", "Labels", QT_TRANSLATE_NOOP("App::Property", "Per cut face: the label debossed there and its height, or why there is none"), None, 1),
        ("App::PropertyFloat", "LabelVolume", "Labels", QT_TRANSLATE_NOOP("App::Property", "Volume (mm³) the labels take out of the piece"), 0.0, 2),
        ("App::PropertyString", "LabelOutlines", "Labels", QT_TRANSLATE_NOOP("App::Property", "The labels' outlines and planes (JSON: cad.labels.label_piece)"), "", 2),
    )

    def execute(self, obj):
        fuzz = obj.Chop.BooleanFuzz.Value
        raw, memo = self.cut(obj, fuzz)
        # labels first: they keep MinWall clear of every connector's footprint, so they and the
        # connectors' booleans never meet, and an edit of a connector's size or clearance
        # redoes the connector booleans alone on the labelled piece kept from before
        labelled = self.labelled(obj, raw, memo=memo)
        # the last few joined results, by what the connectors are: an undo, a redo or an edit
        # back to an earlier value finds its piece (and pose) made already
        key = ("joined", id(labelled), Chop.printer(obj.Chop).tobytes(),
               tuple(Connector.key(c, obj) for c in obj.Connectors))
        joined = memo.setdefault("joined", OrderedDict())
        if key not in joined:
            shape, issues, added = Connector.apply(raw, obj, obj.Connectors, fuzz, onto=labelled)
            if memo.get("measured", (None,))[0] is not labelled:
                memo["measured"] = (labelled, {})
            joined[key] = (labelled, shape, issues, shapes.print_pose(
                labelled, Chop.printer(obj.Chop), self.known_frames(obj), added,
                memo=memo["measured"][1]))
            while len(joined) > JOINED_KEPT:
                joined.popitem(last=False)
        joined.move_to_end(key)
        _, shape, issues, pose = joined[key]
        obj.ConnectorIssues = issues
        # FreeCAD puts a feature's Placement on the shape it is given: give it the shape's own
        # (an uncut piece keeps the source's placement; cut ones come out of OCC placed already).
        obj.Placement = shape.Placement
        obj.Shape = shape
        self.set_pose(obj, pose)

    def cut(self, obj, fuzz):
        """(the piece cut from the source, before labels and connectors; a memo of the label
        work done on it), both kept in this session while the source shape, the piece's cut
        planes and the fuzz stay as they are."""
        source = source_shape(obj.Chop.Source)
        steps = self.steps(obj)
        key = (tuple(steps), fuzz, tuple(source.Placement.toMatrix().A))
        kept = getattr(self, "_cut", None)
        if kept is None or kept[1] != key or not kept[0].isPartner(source):
            kept = self._cut = (source, key, shapes.cut_piece(source, steps, fuzz), {})
        return kept[2], kept[3]

    @staticmethod
    def labelled(obj, shape, mesh=None, memo=None):
        """The shape (or trimesh ``mesh``) with the Chop's labels debossed, when Labels is on;
        records LabelNotes and LabelVolume. ``memo``: a dict of label work on this very shape
        (labels.label_piece)."""
        chop = obj.Chop
        if not getattr(chop, "Labels", False):
            obj.LabelNotes, obj.LabelVolume, obj.LabelOutlines = [], 0.0, ""
            return mesh if mesh is not None else shape
        from . import labels
        result, notes, removed, placed = labels.label_piece(
            obj, shape, Piece.label_faces(obj), mesh, chop.LabelHeight.Value,
            chop.LabelDepth.Value, memo)
        obj.LabelNotes, obj.LabelVolume = notes, removed
        obj.LabelOutlines = json.dumps(placed) if placed else ""
        return result

    @staticmethod
    def label_faces(obj):
        """[(cut plane, outward normal, offset, text, connectors)] for the piece's cut faces, as
        labels.label_piece debosses them: text "7→3" on the face of each cut, 7 this piece's
        number and 3 that of the piece across the largest section it shares on that cut (just
        "7" where the chop's sections say none); connectors: [(centre, circumradius, clearance,
        peg)] of those on that cut (labels.keepouts)."""
        from .labels import ARROW
        chop = obj.Chop
        planes = members(chop, CutPlane)
        number = {p.Name: k for k, p in enumerate(members(chop, Piece), 1)}
        leaves = plan_of(chop).leaves
        leaf_number = {leaf: k for k, leaf in enumerate(leaves, 1)}
        mine = leaves[number[obj.Name] - 1] if number.get(obj.Name, 0) <= len(leaves) else None
        sections = json.loads(chop.Sections) if chop.Sections else []
        found = []
        for plane, (normal, offset) in zip(obj.Cuts, Piece.cut_faces(obj)):
            cut = planes.index(plane) if plane in planes else None
            across = [(s["area_mm2"], s["above"] if s["below"] == mine else s["below"])
                      for s in sections if s["cut"] == cut and mine in (s["below"], s["above"])]
            text = str(number[obj.Name])
            if across:
                other = leaf_number.get(max(across)[1])
                text += f"{ARROW}{other}" if other else ""
            # a dowel's hole is a hole on either piece, never a peg
            connectors = [(tuple(Connector.placement(c).Base), c.Circumradius.Value,
                           c.Clearance.Value,
                           Connector.role(c, obj) == "male" and c.Type != "Dowel")
                          for c in obj.Connectors if c.Cut == plane]
            found.append((plane, normal, offset, text, connectors))
        return found

    @staticmethod
    def steps(obj):
        """[(normal, offset, side)] of the piece's cell, from its cut planes as they are now."""
        if len(obj.Cuts) != len(obj.Sides):
            raise shapes.ShapeError(f"{obj.Label}: Cuts and Sides differ in length")
        return [(*CutPlane.plane(cut), side) for cut, side in zip(obj.Cuts, obj.Sides)]

    @staticmethod
    def cut_faces(obj):
        """[(outward normal (3,), offset)] of the piece's cut planes: n·x = offset on the plane,
        the normal pointing out of the piece."""
        faces = []
        for normal, offset, side in Piece.steps(obj):
            sign = 1.0 if side < 0 else -1.0           # side −1 keeps n·x ≤ d: out is +n
            faces.append((sign * np.asarray(normal, float), sign * offset))
        return faces

    @staticmethod
    def known_frames(obj):
        return [np.reshape(obj.SearchFrame, (3, 3))] if len(obj.SearchFrame) == 9 else []

    @staticmethod
    def set_pose(obj, pose):
        rotation, extents, fits = pose
        obj.FitsPrinter = fits
        obj.PrintExtents = App.Vector(*extents)
        obj.PrintRotation = App.Rotation(shapes.to_matrix(rotation))

    @staticmethod
    def print_rotation(obj):
        """PrintRotation as a (3, 3) array."""
        m = obj.PrintRotation.toMatrix()
        return np.array([[m.A11, m.A12, m.A13], [m.A21, m.A22, m.A23], [m.A31, m.A32, m.A33]])


class Connector(Proxy):
    """One connector on a cut: a pentagonal peg on the Male piece in a socket of the Female piece,
    (Key) a rectangular tongue along a thin wall in a groove of the Female piece (Circumradius:
    half its length; Length: its height), or (Dowel) a pin (this object's shape, printed as a
    piece of its own) in a hole through both. PlanePlacement is its place in its cut plane's
    coordinates (z = 0 on the plane, +z into the female piece, a key along x), so it follows the
    plane when the plane moves."""
    TYPE = "Chopper::Connector"
    PROPERTIES = (
        ("App::PropertyLink", "Chop", "Connector", QT_TRANSLATE_NOOP("App::Property", "The chop this connector belongs to"), None, 1),
        ("App::PropertyLink", "Cut", "Connector", QT_TRANSLATE_NOOP("App::Property", "The cut plane it sits on"), None, 1),
        ("App::PropertyLinkHidden", "Male", "Connector", QT_TRANSLATE_NOOP("App::Property", "The piece carrying the peg (dowel: the piece below)"), None, 1),
        ("App::PropertyLinkHidden", "Female", "Connector", QT_TRANSLATE_NOOP("App::Property", "The piece carrying the socket"), None, 1),
        ("App::PropertyEnumeration", "Type", "Connector", QT_TRANSLATE_NOOP("App::Property", "Pentagon (peg and socket), Key (tongue and groove, for thin walls) or Dowel (pin and holes)"), None, 1),
        ("App::PropertyInteger", "Section", "Connector", QT_TRANSLATE_NOOP("App::Property", "Its cross-section component: index into the Chop's Sections"), 0, 1),
        ("App::PropertyPlacement", "PlanePlacement", "Connector", QT_TRANSLATE_NOOP("App::Property", "Place on the cut plane, in the plane's coordinates"), None, 0),
        ("App::PropertyLength", "Circumradius", "Size", QT_TRANSLATE_NOOP("App::Property", "Peg (or pin) circumradius; a key's half-length (its width is half this)"), 5.0, 0),
        ("App::PropertyLength", "Length", "Size", QT_TRANSLATE_NOOP("App::Property", "How far it reaches into the mating piece"), 10.0, 0),
        ("App::PropertyLength", "Clearance", "Size", QT_TRANSLATE_NOOP("App::Property", "Gap between peg and socket walls"), 0.2, 0),
        ("App::PropertyLength", "DepthClearance", "Size", QT_TRANSLATE_NOOP("App::Property", "Gap at the bottom of the socket"), 0.3, 0),
        ("App::PropertyLength", "TipChamfer", "Size", QT_TRANSLATE_NOOP("App::Property", "Chamfer on the peg's tip"), 0.4, 0),
        ("App::PropertyLength", "MinWall", "Size", QT_TRANSLATE_NOOP("App::Property", "Material required around the socket (a key's groove: this, or the key's width where less)"), 1.2, 0),
    )
    TYPES = ["Pentagon", "Dowel", "Key"]

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        self.ensure_enumeration(obj, "Type", self.TYPES)

    def execute(self, obj):
        prism = core_joints.body(self.size(obj))
        obj.Placement = self.placement(obj)
        obj.Shape = joints.placed(prism, obj.Placement)

    @staticmethod
    def placement(obj):
        return obj.Cut.Placement.multiply(obj.PlanePlacement)

    @staticmethod
    def size(obj):
        return core_joints.Size(obj.Type.lower(), obj.Circumradius.Value, obj.Length.Value,
                                obj.Clearance.Value, obj.DepthClearance.Value,
                                obj.TipChamfer.Value, obj.MinWall.Value)

    @staticmethod
    def role(obj, piece):
        if obj.Type == "Dowel":
            return "above" if obj.Female == piece else "below"
        return "male" if obj.Male == piece else "female"

    @staticmethod
    def key(obj, piece):
        """What the connector's booleans on ``piece`` are made of, as a hashable value."""
        return (obj.Name, Connector.role(obj, piece), tuple(Connector.placement(obj).toMatrix().A),
                tuple(vars(Connector.size(obj)).values()))

    @staticmethod
    def tools(piece, connectors):
        """Per connector of the piece: (connector, placement, size, core.joints.tools(...))."""
        return [(c, Connector.placement(c), Connector.size(c),
                 core_joints.tools(Connector.size(c), Connector.role(c, piece))) for c in connectors]

    @staticmethod
    def apply(raw, piece, connectors, fuzz=0.0, onto=None):
        """The piece's shape (``onto``, default ``raw``: the piece as cut, perhaps labelled
        since) with its pegs fused and its sockets or holes cut, and the problems found on the
        B-rep ``raw``: a socket (or hole) without MinWall of this piece's material around it,
        or a peg whose footprint is not on this piece's face; and the solids fused on (pegs,
        keys). ``fuzz``: the Chop's BooleanFuzz (0: exact booleans)."""
        fuzzy = (fuzz,) if fuzz else ()
        fuse, cut, checks = [], [], []
        tools = Connector.tools(piece, connectors)
        for c, place, size, (adds, takes, check, what) in tools:
            fuse += [joints.placed(p, place) for p in adds]
            cut += [joints.placed(p, place) for p in takes]
            checks.append(joints.placed(check, place))
        issues = [_issue(c, what, size, outside)
                  for (c, _, size, (_, _, _, what)), check, outside
                  in zip(tools, checks, _outside(checks, raw, fuzzy))
                  if outside > 1e-4 * check.Volume]
        shape = raw if onto is None else onto
        if fuse:
            shape = shape.fuse(fuse, *fuzzy)
        if cut:
            shape = shape.cut(cut, *fuzzy)
        if fuse or cut:
            solids = shape.Solids
            shape = solids[0] if len(solids) == 1 else Part.makeCompound(solids)
        return shape, issues, fuse

    @staticmethod
    def volume_change(obj):
        """Volume (mm³) this connector adds to the pieces it joins (see core.joints)."""
        return core_joints.volume_change(Connector.size(obj))


def _outside(envelopes, shape, fuzzy):
    """[mm³] of each envelope outside the shape. Envelopes whose boxes meet no other's are cut
    by the shape in one boolean (one per envelope cost 0.2 s each on a B-spline vase piece), each
    solid of the result counted to the one envelope whose box holds it."""
    boxes = [e.BoundBox for e in envelopes]
    apart = [k for k, box in enumerate(boxes)
             if not any(j != k and box.intersect(other) for j, other in enumerate(boxes))]
    volumes = [None] * len(envelopes)
    if len(apart) > 1:
        volumes = [0.0 if k in apart else None for k in range(len(envelopes))]
        rest = Part.makeCompound([envelopes[k] for k in apart]).cut(shape, *fuzzy)
        for solid in rest.Solids:
            holders = [k for k in apart if _holds(boxes[k], solid.BoundBox)]
            if len(holders) != 1:            # cannot tell: measure these one by one
                volumes = [None] * len(envelopes)
                break
            volumes[holders[0]] += solid.Volume
    return [envelopes[k].cut(shape, *fuzzy).Volume if v is None else v
            for k, v in enumerate(volumes)]


def _holds(box, inner, tolerance=1e-6):
    return (box.XMin - tolerance <= inner.XMin and inner.XMax <= box.XMax + tolerance
            and box.YMin - tolerance <= inner.YMin and inner.YMax <= box.YMax + tolerance
            and box.ZMin - tolerance <= inner.ZMin and inner.ZMax <= box.ZMax + tolerance)


def _issue(connector, what, size, outside):
    return (f"{connector.Label}: {what} has less than {size.wall:g} mm of material around it "
            f"({outside:.2f} mm³ of its envelope is outside the piece)")


class MeshPiece(Piece):
    """A piece of a mesh source (Mesh::FeaturePython): the source mesh cut by its cell with exact
    mesh booleans (manifold3d), never through a B-rep."""
    TYPE = "Chopper::MeshPiece"

    def execute(self, obj):
        from ..core import meshcut, obb
        from . import meshes
        piece = meshcut.cut_cell(meshes.to_trimesh(obj.Chop.Source.Mesh), self.steps(obj))
        tools = Connector.tools(obj, obj.Connectors)
        matrices = [_matrix(place) for _, place, _, _ in tools]
        piece, outside = meshcut.join(
            piece, [(p, m) for (_, _, _, t), m in zip(tools, matrices) for p in t[0]],
            [(p, m) for (_, _, _, t), m in zip(tools, matrices) for p in t[1]],
            [(t[2], m) for (_, _, _, t), m in zip(tools, matrices)])
        obj.ConnectorIssues = [_issue(c, t[3], size, volume) for (c, _, size, t), (volume, total)
                               in zip(tools, outside) if volume > 1e-4 * total]
        piece = self.labelled(obj, None, piece)
        obj.Mesh = meshes.to_freecad(piece)
        self.set_pose(obj, obb.print_pose(piece.vertices, Chop.printer(obj.Chop),
                                          self.known_frames(obj)))


def _matrix(placement):
    """(4, 4) numpy matrix of a FreeCAD placement."""
    return np.array(placement.toMatrix().A, float).reshape(4, 4)


def source_shape(obj):
    """A document object's shape where the 3D view shows it: through Part.getShape, which
    follows an App::Link (and its placement) to what it links, and moved by the placements of
    the containers (App::Part) holding the object. A copy: the object is never changed."""
    shape = Part.getShape(obj)
    parent = obj.getParentGeoFeatureGroup()
    while parent is not None:
        shape.Placement = parent.Placement.multiply(shape.Placement)
        parent = parent.getParentGeoFeatureGroup()
    return shape


def members(chop, proxy_class):
    """The chop's objects of a feature class (its planes, pieces or connectors), by Name. Cheap
    enough for the tree (the view provider's claimChildren): only the Chop's in-list is read.
    Objects deleted but kept for undo stay in InList on FreeCAD 1.0 with Name None: they are
    not the chop's any more."""
    live = (chop.Document.getObject(o.Name) if o.Name else None for o in chop.InList)
    found = {o.Name: o for o in live
             if o is not None and isinstance(getattr(o, "Proxy", None), proxy_class)}
    return [found[name] for name in sorted(found)]


def plan_of(chop):
    from ..core.plan import Plan
    return Plan.from_dict(json.loads(chop.Plan))
