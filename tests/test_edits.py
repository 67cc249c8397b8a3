"""Edits of a chop rebuild only what they change: a piece keeps its cut from the source and its
labels across edits of its connectors, so a clearance edit redoes the connector booleans alone,
a moved connector redoes its two pieces alone, and undo and redo find the pieces made before.
Each result is the one a rebuild from nothing gives."""

import pytest

from test_joints import chop_bar


@pytest.fixture
def counted(monkeypatch):
    """{"cut": cuts of a piece from the source, "pieces": [names of the pieces recomputed],
    "joined": pieces joined to their connectors}, counted around the real functions (they
    still run)."""
    from ChopperWorkbench.cad import features, shapes
    seen = {"cut": 0, "pieces": [], "joined": 0}
    cut_piece, execute = shapes.cut_piece, features.Piece.execute
    apply = features.Connector.apply

    def counting_apply(*args, **kwargs):
        seen["joined"] += 1
        return apply(*args, **kwargs)

    def counting_cut(*args, **kwargs):
        seen["cut"] += 1
        return cut_piece(*args, **kwargs)

    def counting_execute(self, obj):
        seen["pieces"].append(obj.Name)
        return execute(self, obj)

    monkeypatch.setattr(shapes, "cut_piece", counting_cut)
    monkeypatch.setattr(features.Piece, "execute", counting_execute)
    monkeypatch.setattr(features.Connector, "apply", staticmethod(counting_apply))
    return seen


def _shapes(chop):
    from ChopperWorkbench.cad import document
    return {p.Name: p.Shape.copy() for p in document.pieces_of(chop)}


def _rebuilt_from_nothing(chop):
    """Each piece's shape as a recompute with nothing kept makes it."""
    from ChopperWorkbench.cad import document
    for piece in document.pieces_of(chop):
        piece.Proxy._cut = None
        piece.touch()
    chop.Document.recompute()
    return _shapes(chop)


def _assert_same(shapes, expected):
    assert shapes.keys() == expected.keys()
    for name, shape in shapes.items():
        other = expected[name]
        assert shape.isValid() and shape.Volume == pytest.approx(other.Volume, rel=1e-9)
        # the same solid, not one of the same volume: nothing of either outside the other
        assert shape.cut(other).Volume < 1e-6 * other.Volume
        assert other.cut(shape).Volume < 1e-6 * other.Volume


def test_a_clearance_edit_redoes_only_the_connectors_and_equals_a_rebuild(doc, counted):
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    before = _shapes(chop)
    assert all(p.LabelOutlines for p in document.pieces_of(chop))   # labelled: kept too
    counted["cut"], counted["pieces"] = 0, []
    chop.Clearance = 0.3
    doc.recompute()
    assert counted["cut"] == 0                        # no piece cut from the source again
    assert sorted(counted["pieces"]) == sorted(before)   # each has connectors: each redone
    for connector in document.connectors_of(chop):
        assert connector.Clearance.Value == pytest.approx(0.3)
    edited = _shapes(chop)
    volume = lambda shapes: sum(s.Volume for s in shapes.values())   # noqa: E731
    assert volume(edited) < volume(before) - 1.0       # the sockets are wider: less material
    _assert_same(edited, _rebuilt_from_nothing(chop))


def test_a_moved_connector_redoes_its_two_pieces_alone(doc, counted):
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    connector = document.connectors_of(chop)[0]
    pair = sorted((connector.Male.Name, connector.Female.Name))
    others = [p.Name for p in document.pieces_of(chop) if p.Name not in pair]
    assert others                                      # the bar's third piece
    counted["cut"], counted["pieces"] = 0, []
    placement = connector.PlanePlacement
    placement.Base.y += 4.0
    connector.PlanePlacement = placement
    doc.recompute()
    assert sorted(counted["pieces"]) == pair and counted["cut"] == 0
    _assert_same(_shapes(chop), _rebuilt_from_nothing(chop))


def test_undo_and_redo_of_an_edit_make_no_boolean(doc, counted):
    chop, _ = chop_bar(doc)
    doc.UndoMode = 1
    original = _shapes(chop)
    doc.openTransaction("Clearance")
    chop.Clearance = 0.35
    doc.commitTransaction()
    doc.recompute()
    edited = _shapes(chop)
    counted["cut"] = counted["joined"] = 0
    doc.undo()
    doc.recompute()
    assert chop.Clearance.Value == pytest.approx(0.2)
    _assert_same(_shapes(chop), original)
    doc.redo()
    doc.recompute()
    assert chop.Clearance.Value == pytest.approx(0.35)
    _assert_same(_shapes(chop), edited)
    # each piece as it was before is kept: no boolean at all
    assert counted["cut"] == 0 and counted["joined"] == 0
