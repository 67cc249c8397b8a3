"""`chopper chop INPUT --printer XxYxZ --out DIR`: the whole pipeline without a screen.

Exit codes: 0 done; 2 bad input or settings (one line on stderr says what and what to do;
nothing written), or pieces written but some cross-sections too thin for any connector (unless
--allow-missing-connectors); 1 internal failure (the traceback goes to a log file whose path is
printed); 130 interrupted."""

import argparse
import contextlib
import json
import logging
import math
import os
import signal
import sys
import tempfile
import time
import traceback

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_STOPPED_EARLY = 3      # Ctrl-C during the search: the best plan so far was finished and written
# A model that needs more pieces than this (by its volume alone) has the wrong units or printer:
# the search would run for hours.
MAX_PIECES = 1000


class UsageError(ValueError):
    pass


def printer_size(text):
    """'200x200x200' (or with X, ×, commas) → (200.0, 200.0, 200.0)."""
    parts = text.lower().replace("×", "x").replace(",", "x").split("x")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"'{text}' is not a printer size; write it as XxYxZ in "
                                         "mm, e.g. 200x200x200")
    if not all(0 < v < float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"'{text}': every printer side must be a number more "
                                         "than 0 mm; write it as XxYxZ in mm, e.g. 200x200x200")
    return values


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        """One line, not the usage block: 'chopper: <what is wrong>; see chopper chop --help'."""
        self.exit(EXIT_BAD_INPUT, f"chopper: {message} (see 'chopper chop --help')\n")


def weight(text):
    """'seam=0.2' → ('seam', 0.2)."""
    name, _, value = text.partition("=")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME=VALUE, e.g. seam=0.2") from None


def vector(text):
    """'0,0,1' → (0.0, 0.0, 1.0), not all zero."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not any(values):
        raise argparse.ArgumentTypeError(f"'{text}' is not a direction; write X,Y,Z, e.g. 0,0,1")
    return values


def face_names(text):
    """'Face3,Face7' → ['Face3', 'Face7']."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not all(n.startswith("Face") and n[4:].isdigit() for n in names):
        raise argparse.ArgumentTypeError(f"'{text}' is not a list of faces like Face3,Face7")
    return names


def _parser():
    from .core.connectors import KINDS, ConnectorSettings
    from .core.problem import SearchSettings
    from .cad.openscad import TIMEOUT_S
    search, joints = SearchSettings(printer=(1.0, 1.0, 1.0)), ConnectorSettings()  # defaults
    parser = _Parser(
        prog="chopper", description="Split a model too big for a 3D printer into printable "
        "pieces with planar cuts (after Chopper, Luo et al. 2012).")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    chop = commands.add_parser(
        "chop", help="chop a model into pieces that fit the printer",
        description="Chop INPUT into pieces that fit the printer. Writes into DIR, per piece, a "
        ".step and an .stl (CAD input) or an .stl and a .3mf (mesh input), the parametric .FCStd "
        "document and report.json.")
    chop.add_argument("input", metavar="INPUT",
                      help="model: .step/.stp, .brep, .FCStd (see --object), a mesh "
                      ".stl/.obj/.ply/.3mf (repaired if it is not closed, with a warning), or "
                      "an OpenSCAD .scad (see -D, --openscad)")
    chop.add_argument("--printer", required=True, type=printer_size, metavar="XxYxZ",
                      help="printer build volume in mm, e.g. 200x200x200")
    chop.add_argument("--out", required=True, metavar="DIR",
                      help="output folder (created; must be empty unless --overwrite)")
    chop.add_argument("--scale", type=float, default=1.0, metavar="S",
                      help="multiply the model by S first, e.g. 1000 for a model in metres "
                      "(default 1)")
    chop.add_argument("--object", metavar="LABEL",
                      help="for .FCStd input: the label of the solid to chop (default: the only "
                      "or the largest solid)")
    chop.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                      help=".scad input: set a variable of the model, as OpenSCAD's -D does "
                      "(repeatable), to chop a variant; chop.scad keeps the values")
    chop.add_argument("--openscad", metavar="PATH",
                      help=".scad input: the OpenSCAD binary (default: $OPENSCAD, else "
                      "openscad on PATH)")
    chop.add_argument("--openscad-timeout", type=float, default=TIMEOUT_S, metavar="S",
                      help=".scad input: the longest an OpenSCAD run may take (default "
                      f"{TIMEOUT_S:g})")
    chop.add_argument("--solid", type=int, metavar="N",
                      help="chop only the Nth separate solid (or mesh body) of the input, in "
                      "file order; by default each is chopped on its own into DIR/<name>-solidN")
    chop.add_argument("--beam-width", type=int, default=search.beam_width, metavar="N",
                      help="trees kept at each search step; larger is slower and may find "
                      f"better cuts (default {search.beam_width})")
    chop.add_argument("--time-limit", type=float, default=search.time_limit, metavar="S",
                      help="seconds of beam search; then its best tree so far is finished "
                      "greedily, and the better of it and the quick plan made first is used, "
                      "so every piece still fits (default: no limit). Ctrl-C "
                      "during the search does the same at once (exit status "
                      f"{EXIT_STOPPED_EARLY}); Ctrl-C twice stops without writing")
    chop.add_argument("--overhang", type=float, default=search.overhang_deg, metavar="DEG",
                      help="faces leaning out more than this from vertical need support: the "
                      "search prefers pieces that need little, and each piece goes on the bed "
                      "where it needs least (default "
                      f"{search.overhang_deg:g}, as PrusaSlicer's stock profiles)")
    chop.add_argument("--plane-spacing", type=float, default=search.plane_spacing, metavar="MM",
                      help="distance between candidate cut offsets, in mm (default "
                      f"{search.plane_spacing:g})")
    chop.add_argument("--connector", choices=KINDS, default=joints.kind,
                      help="joints on the cut faces: 'auto' (pegs where they fit, keys on walls "
                      "too thin for one; default), 'pentagon' (a pentagonal peg on one piece in "
                      "a socket of the other), 'key' (a rectangular tongue along the wall in a "
                      "groove), 'dowel' (a hole in both pieces and a separate pin piece), "
                      "'none' (glue only)")
    chop.add_argument("--connector-radius", type=float, default=joints.radius, metavar="MM",
                      help="preferred connector circumradius; thin sections get smaller ones, "
                      f"down to --min-connector-radius (default {joints.radius:g})")
    chop.add_argument("--min-connector-radius", type=float, default=joints.min_radius,
                      metavar="MM",
                      help="the smallest connector circumradius: the search keeps room for at "
                      "least this on every cross-section, and refuses fins thinner than 3 × it "
                      f"(default {joints.min_radius:g})")
    chop.add_argument("--connector-length", type=float, metavar="MM",
                      help="how far a connector reaches into the mating piece (default 2 × "
                      "its circumradius)")
    chop.add_argument("--clearance", type=float, default=joints.clearance, metavar="MM",
                      help=f"gap between peg and socket walls, per side (default "
                      f"{joints.clearance:g})")
    chop.add_argument("--depth-clearance", type=float, default=joints.depth_clearance,
                      metavar="MM", help="gap at the bottom of a socket (default "
                      f"{joints.depth_clearance:g})")
    chop.add_argument("--min-wall", type=float, default=joints.min_wall, metavar="MM",
                      help=f"material required around every socket (default {joints.min_wall:g})")
    chop.add_argument("--seed", type=int, default=joints.seed, metavar="N",
                      help="seed of the connector placement; the same seed gives the same "
                      f"connectors (default {joints.seed})")
    chop.add_argument("--allow-missing-connectors", action="store_true",
                      help="exit 0 even when a cross-section component is too thin for any "
                      "connector (it is glued, and named in the report); otherwise the pieces "
                      "are written and the run exits with 2")
    chop.add_argument("--weight", action="append", default=[], metavar="NAME=VALUE",
                      type=weight, help="objective weight α (repeatable): part, util, "
                      "connector, fragility, seam, symmetry, structure, support; 0 switches one "
                      "off. Defaults are the paper's: 1, 0.05, 1, 1, 0.1, 0.25; connector is 0 "
                      "with --connector none and structure 1 only with --upright; support "
                      "(ours: support volume as much as an average piece costs this many parts) "
                      "2")
    chop.add_argument("--upright", type=vector, metavar="X,Y,Z",
                      help="the model's up direction in use: turns on the structural objective "
                      "(cuts avoid the sections most stressed by its own weight)")
    density = round(search.density * 1e9, 9)        # tonne/mm³ → g/cm³
    chop.add_argument("--density", type=float, default=density, metavar="G_CM3",
                      help="material density for the structural objective (default "
                      f"{density:g}, PLA)")
    chop.add_argument("--youngs-modulus", type=float, default=search.youngs_modulus,
                      metavar="MPA", help="material stiffness for the structural objective "
                      f"(default {search.youngs_modulus:g}, PLA)")
    chop.add_argument("--avoid-faces", type=face_names, default=[], metavar="Face3,Face7",
                      help="CAD input: faces where seams should not run")
    chop.add_argument("--prefer-faces", type=face_names, default=[], metavar="Face1",
                      help="CAD input: faces where seams may run")
    chop.add_argument("--normals", type=int, default=search.normal_count, metavar="N",
                      help="uniform cut directions tried (plus each part's 3 box axes); "
                      f"{search.normal_count} (the paper's subdivided octahedron) by default")
    chop.add_argument("--workers", type=int, default=search.workers, metavar="N",
                      help="processes evaluating cuts (default: all cores)")
    chop.add_argument("--labels", action=argparse.BooleanOptionalAction, default=True,
                      help="deboss each piece's number, and the number of the piece it joins "
                      "(7→3), into its cut faces, clear of connectors and edges by --min-wall "
                      "(default on; --no-labels for none)")
    chop.add_argument("--step", action="store_true",
                      help="mesh input: also write each piece as STEP (one face per triangle)")
    chop.add_argument("--overwrite", action="store_true",
                      help="replace DIR if it already holds files")
    talk = chop.add_mutually_exclusive_group()
    talk.add_argument("--quiet", action="store_true", help="print nothing but errors")
    talk.add_argument("--verbose", action="store_true",
                      help="also print the library's debug detail on stderr (the search's "
                      "size and plan, each file written)")
    return parser


class _LogLine(logging.Formatter):
    """The library's records as the command line's own lines: 'chopper: warning: …'; a debug
    line also names the module it comes from."""

    def format(self, record):
        level = record.levelname.lower()
        if record.levelno < logging.INFO:
            level += " " + record.name.split("ChopperWorkbench.", 1)[-1]
        text = f"chopper: {level}: {record.getMessage()}"
        if record.exc_info:
            text += "\n" + self.formatException(record.exc_info)
        return text


@contextlib.contextmanager
def _library_log(args):
    """Show the library's log (the "ChopperWorkbench" loggers) on stderr while a command runs:
    its warnings and errors, with --verbose its debug detail too, with --quiet only errors."""
    log = logging.getLogger("ChopperWorkbench")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_LogLine())
    level = log.level
    log.setLevel(logging.DEBUG if args.verbose else logging.ERROR if args.quiet
                 else logging.WARNING)
    log.addHandler(handler)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(level)


def main(argv=None):
    args = _parser().parse_args(argv)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    try:
        with _library_log(args):
            return chop_command(args, say)
    except KeyboardInterrupt:
        print("chopper: interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except UsageError as error:
        print(f"chopper: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception:
        error = sys.exc_info()[1]
        text = " ".join(str(error).split()) or type(error).__name__
        try:
            details = f"details in {_write_log(traceback.format_exc())}"
        except OSError as failure:      # /tmp full or read-only: still one line
            details = f"no log written: {failure.strerror}"
        print(f"chopper: internal error: {text} ({details}); nothing was written",
              file=sys.stderr)
        return EXIT_INTERNAL


NUMBERS = ("scale", "plane_spacing", "connector_radius", "min_connector_radius",
           "connector_length", "clearance", "depth_clearance", "min_wall", "density",
           "youngs_modulus", "openscad_timeout")


def chop_command(args, say):
    for name in NUMBERS:
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise UsageError(f"--{name.replace('_', '-')} {value} is not a number; give a "
                             "finite value")
    if args.beam_width < 1:
        raise UsageError("--beam-width must be at least 1")
    if not args.plane_spacing > 0:
        raise UsageError("--plane-spacing must be a positive length in mm")
    if not args.openscad_timeout > 0:
        raise UsageError("--openscad-timeout must be a positive number of seconds")
    from .cad.freecad import FreeCADMissing, ensure_freecad
    try:
        App = ensure_freecad()
    except FreeCADMissing as error:
        raise UsageError(str(error)) from None
    from .cad import export, inputs, openscad, shapes
    from .core import meshcut
    from .core.objectives import default_weights
    from .core.search import SearchError, SearchSettings

    started = time.perf_counter()
    weights = default_weights(connector=args.connector != "none", upright=bool(args.upright))
    for name, value in args.weight:
        if name not in weights:
            raise UsageError(f"unknown objective '{name}' in --weight; use one of "
                             + ", ".join(weights))
        weights[name] = value
    if args.density <= 0 or args.youngs_modulus <= 0:
        raise UsageError("--density and --youngs-modulus must be positive")
    if args.normals < 1:
        raise UsageError("--normals must be at least 1")
    if args.time_limit is not None and not args.time_limit > 0:
        raise UsageError("--time-limit must be a positive number of seconds")
    if not 0 < args.overhang < 90:
        raise UsageError(f"--overhang must be between 0 and 90 degrees from vertical, not "
                         f"{args.overhang:g}")
    from .core.connectors import ConnectorSettings
    joints = ConnectorSettings(args.connector, args.connector_radius,
                               min(args.min_connector_radius, args.connector_radius),
                               args.connector_length, args.clearance, args.depth_clearance,
                               args.min_wall, args.seed)
    try:
        joints.validate()
    except ValueError as error:
        raise UsageError(f"{error} (see --connector-radius, --min-connector-radius, "
                         "--connector-length, --clearance, --min-wall)") from None
    _check_output(args.input, args.out, args.overwrite)
    settings = SearchSettings(printer=args.printer, beam_width=args.beam_width,
                              plane_spacing=args.plane_spacing, weights=weights,
                              **joints.search_room(),
                              upright=args.upright,
                              normal_count=args.normals, workers=args.workers,
                              time_limit=args.time_limit, overhang_deg=args.overhang,
                              density=args.density * 1e-9, youngs_modulus=args.youngs_modulus)
    try:
        with export.staged_folder(args.out, args.overwrite) as staging:
            model = inputs.load(args.input, args.scale, args.object, args.solid, openscad.Options(
                args.openscad, args.defines, args.openscad_timeout))
            for warning in model.warnings:
                print(f"chopper: warning: {warning}", file=sys.stderr)
            if model.kind == "scad-csg" and not args.quiet:
                print(f"chopper: {args.input} read as an exact solid (OpenSCAD's CSG through "
                      f"FreeCAD's importer, {model.scad.seconds:.1f} s)", file=sys.stderr)
            _check_printer(args, joints, model.size())
            solids = model.solids()
            loaded = time.perf_counter()
            if len(solids) == 1:
                reports = [_chop_model(App, model, args, settings, joints, staging, say,
                                       loaded, load_s=loaded - started)]
            else:
                note = ("" if model.mesh is None
                        else meshcut.voids_note(model.mesh, len(solids)))
                say(f"{args.input} holds {len(solids)} separate solids{note}: each is chopped "
                    "on its own, into a folder of its own (choose one with --solid N)")
                folders = []
                for number, solid in enumerate(solids, 1):
                    name = export.file_stem(solid.label)
                    os.mkdir(os.path.join(staging, name))
                    try:
                        data = _chop_model(App, solid, args, settings, joints,
                                           os.path.join(staging, name), say, time.perf_counter())
                    except (UsageError, shapes.ShapeError, SearchError) as error:
                        raise UsageError(f"solid {number} of {len(solids)}: {error} (or chop "
                                         "the others alone with --solid N)") from None
                    folders.append((name, data))
                reports = [data for _, data in folders]
                index = export.solids_report(model, args.input, args.printer, folders,
                                             time.perf_counter() - started)
                with open(os.path.join(staging, "report.json"), "w") as out:
                    json.dump(index, out, indent=1)
    except (shapes.ShapeError, SearchError) as error:
        raise UsageError(str(error)) from None
    pins = sum(1 for data in reports for piece in data["pieces"] if piece.get("pin"))
    pieces = sum(len(data["pieces"]) for data in reports) - pins
    connectors = sum(len(data["connectors"]) for data in reports)
    say(f"{pieces} pieces" + (f" and {pins} dowel pins" if pins else "")
        + f", {connectors} connectors, written to {os.path.abspath(args.out)} in "
        f"{time.perf_counter() - started:.1f} s")
    stopped = [data["search"]["stopped"] for data in reports if data["search"]["stopped"]]
    glued = sum(len(data["sections_without_connector"]) for data in reports)
    if glued:
        what = (f"{glued} cross-section part(s) have no connector and must be glued (listed "
                f"with the reason in {os.path.join(args.out, 'report.json')}"
                + (", each solid's" if len(reports) > 1 else "")
                + ", sections_without_connector)")
        if args.allow_missing_connectors:
            print(f"chopper: warning: {what}", file=sys.stderr)
        else:   # the pieces are written, complete: but not the joints that were asked for
            print(f"chopper: {what}; the pieces are written: pass --allow-missing-connectors "
                  "to accept glue there, or try a smaller --min-connector-radius or "
                  "--min-wall, or --connector none", file=sys.stderr)
            return EXIT_BAD_INPUT
    from .core.search import ASKED
    return EXIT_STOPPED_EARLY if ASKED in stopped else EXIT_OK


class _Hurry:
    """Ctrl-C during the search: the first asks the search to finish its best tree now (it is
    then written as usual), a second one interrupts (nothing is written)."""

    def __init__(self):
        self.asked = False

    def __call__(self):
        return self.asked

    def __enter__(self):
        self.previous = signal.signal(signal.SIGINT, self._interrupt)
        return self

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self.previous)

    def _interrupt(self, signum, frame):
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True
        print("chopper: Ctrl-C: finishing the best plan so far (Ctrl-C "
              "again to stop and write nothing)", file=sys.stderr, flush=True)


def _search_line(seconds, settings, plan):
    """The search's stage line: its time, and its time limit and whether it was reached."""
    from .core.search import ASKED, TIME_LIMIT
    limit = ("no time limit" if settings.time_limit is None
             else f"time limit {settings.time_limit:g} s")
    if plan.stopped == TIME_LIMIT:
        limit += " reached: the best plan then was kept"
    elif plan.stopped == ASKED:
        limit += "; stopped by Ctrl-C: the best plan then was kept"
    first = ("" if plan.first_plan_s is None
             else f"first complete plan after {plan.first_plan_s:.1f} s; ")
    return f"search: {seconds:.1f} s ({first}{limit})"


def _chop_model(App, model, args, settings, joints, folder, say, started, load_s=0.0):
    """Search, place connectors, build the document and write one solid's pieces, its .FCStd
    and report.json into ``folder``; ``started``: when this solid's chop began, ``load_s``:
    what reading (and repairing) the input took before. Returns the report."""
    from .cad import document, export, printing, scad_out
    (sx, sy, sz), volume = model.size()
    kind = "mesh" if model.mesh is not None else "solid"
    say(f"{model.label}: {kind} {sx:.1f} x {sy:.1f} x {sz:.1f} mm, {volume:.0f} mm³; "
        f"printer {_size(args.printer)} mm")

    def progress(p):
        best = min(p.beam)
        if p.step == 0:
            say(f"first plan: {best[1]} parts, f={best[0]:.4f}, {p.elapsed_s:.1f} s; the beam "
                "search looks for a better one")
            return
        say(f"step {p.step}: {len(p.beam)} trees, best f={best[0]:.4f} "
            f"({best[1]} parts, {best[2]} fit), {p.candidates} cuts evaluated, "
            f"{p.elapsed_s:.1f} s")

    doc = App.newDocument(export.file_stem(model.label))
    try:
        if model.mesh is not None:
            if args.avoid_faces or args.prefer_faces:
                raise UsageError("--avoid-faces and --prefer-faces name faces of a CAD solid; a "
                                 "mesh has none")
            from .cad import meshes
            source = doc.addObject("Mesh::Feature", "Source")
            source.Label, source.Mesh = model.label, meshes.to_freecad(model.mesh)
            with _Hurry() as hurry:
                plan, search_info, mesh = document.plan_for_mesh(model.mesh, settings, progress,
                                                                 should_hurry=hurry)
        else:
            source = doc.addObject("Part::Feature", "Source")
            source.Label, source.Shape = model.label, model.shape
            with _Hurry() as hurry:
                plan, search_info, mesh = document.plan_for(
                    model.shape, settings, progress, avoid=args.avoid_faces,
                    prefer=args.prefer_faces, should_hurry=hurry)
            if search_info.get("tessellation_closed"):
                model.warnings.append(search_info["tessellation_closed"])
                print(f"chopper: warning: {search_info['tessellation_closed']}", file=sys.stderr)
        searched = time.perf_counter()
        say(_search_line(searched - started, settings, plan))
        layout = document.connector_layout(mesh, plan, settings.printer, joints,
                                           search_info["deflection_mm"])
        placed = time.perf_counter()
        say(f"connectors: {placed - searched:.1f} s ({len(layout.connectors)} placed)")
        chop = document.build(doc, source, plan, settings, args.avoid_faces, args.prefer_faces,
                              layout, joints, labels=args.labels)
        _check_pieces(chop)
        for warning in document.separate_bodies_warnings(chop):
            model.warnings.append(warning)
            print(f"chopper: warning: {warning}", file=sys.stderr)
        built = time.perf_counter()
        say(f"cutting: {built - placed:.1f} s ({len(document.pieces_of(chop))} pieces, their "
            "connectors and labels)")
        poses = printing.print_poses(chop)
        files = export.write_pieces(chop, folder, mesh_step=args.step)
        print_ready = printing.write_print_ready(chop, folder, poses, model.label)
        scad_files = scad_out.write(chop, folder, model.scad, model.scale)
        doc_name = export.file_stem(model.label) + ".FCStd"
        doc.saveAs(os.path.join(folder, doc_name))
        exported = time.perf_counter()
        say(f"export: {exported - built:.1f} s")
        timings = {"load": load_s, "search": searched - started, "connectors": placed - searched,
                   "connector_sites": layout.seconds["sites"],
                   "connector_annealing": layout.seconds["anneal"],
                   "cad": built - placed, "export": exported - built,
                   "total": load_s + exported - started}
        data = export.report(chop, os.path.abspath(args.input), files, timings, {
            "document": doc_name, "chop_scad": scad_files, "search": {
                **search_info, "beam_width": args.beam_width,
                "plane_spacing_mm": args.plane_spacing, "normals": args.normals,
                "connector": args.connector, "connector_radius_mm": args.connector_radius,
                "min_connector_radius_mm": joints.min_radius, "weights": settings.weights,
                "upright": args.upright, "workers": args.workers,
                "time_limit_s": settings.time_limit, "stopped": plan.stopped or None,
                "first_plan_s": plan.first_plan_s},
            "freecad": export.freecad_version(), "warnings": model.warnings, **print_ready},
            kind=model.kind, scad=model.scad, poses=poses)
        data["input"].update(scale=model.scale, solid=model.solid, object=model.object)
        with open(os.path.join(folder, "report.json"), "w") as out:
            json.dump(data, out, indent=1)
        return data
    finally:
        App.closeDocument(doc.Name)


def _check_output(input_path, out, overwrite):
    """Refuse an --out that --overwrite would replace together with the input in it."""
    source, folder = os.path.realpath(input_path), os.path.realpath(out)
    if overwrite and os.path.commonpath([source, folder]) == folder:
        raise UsageError(f"the input {input_path} is inside --out {out}, which --overwrite "
                         "replaces; choose another --out folder")


def _check_printer(args, joints, size):
    """Refuse a printer too small for the model before searching: one that cannot hold a piece
    with the smallest connector (when the model certainly needs a cut), or on which the model
    needs more than MAX_PIECES pieces by its volume alone."""
    extents, volume = size
    printer = sorted(args.printer)
    capacity = printer[0] * printer[1] * printer[2]
    model = f"{args.input} ({' x '.join(f'{e:.4g}' for e in extents)} mm)"
    if args.connector != "none" and volume > capacity:
        smallest = min(joints.min_radius, joints.radius)
        across = 2 * (joints.hole_radius(smallest) + joints.min_wall)
        deep = smallest / joints.radius * joints.full_length + joints.depth_clearance \
            + joints.min_wall
        need = sorted((across, across, deep))
        if any(p < n for p, n in zip(printer, need)):
            raise UsageError(
                f"a {_size(args.printer)} mm printer is smaller than one connector: the "
                f"smallest ({args.connector}, {smallest:g} mm in radius, in its socket with "
                f"{joints.min_wall:g} mm walls) needs {' x '.join(f'{n:.3g}' for n in need)} mm "
                "of a piece; use a bigger --printer, or --connector none")
    pieces = math.ceil(volume / capacity)
    if pieces > MAX_PIECES:
        raise UsageError(f"{model} needs at least {pieces} pieces on a "
                         f"{_size(args.printer)} mm printer, more than the {MAX_PIECES} a search "
                         "can handle; check the --printer size, and the model's units (--scale)")


def _check_pieces(chop):
    """Refuse to write pieces that are not what we promise: valid, fitting, conserving volume."""
    from .cad.document import pieces_of
    from .cad.export import expected_volume, piece_valid, piece_volume, volume_check
    pieces = pieces_of(chop)
    issues = [issue for p in pieces for issue in p.ConnectorIssues]
    if issues:
        raise RuntimeError("; ".join(issues))
    bad = [p.Label for p in pieces if not piece_valid(p)]
    if bad:
        raise RuntimeError(f"{', '.join(bad)} is not a valid closed solid")
    too_big = [p.Label for p in pieces if not p.FitsPrinter]
    if too_big:
        raise RuntimeError(f"{', '.join(too_big)} does not fit the printer")
    if not volume_check(chop).ok:
        total, expected = sum(piece_volume(p) for p in pieces), expected_volume(chop)
        raise RuntimeError(f"pieces hold {total:.1f} mm³ but should hold {expected:.1f} mm³ "
                           "(the input's volume with the connectors' pegs and sockets)")


def _size(printer):
    return "x".join(f"{v:g}" for v in printer)


def _write_log(text):
    handle, path = tempfile.mkstemp(prefix="chopper-", suffix=".log")
    with os.fdopen(handle, "w") as log:
        log.write(text)
    return path


if __name__ == "__main__":
    sys.exit(main())
