"""The print judge: PrusaSlicer's command line (the Debian package `prusa-slicer`, 2.5) slicing a
plate with the stock profile a new Prusa owner prints PLA with, and what its G-code says: print
time, filament, and the share of the filament that went into support.

The profile is PrusaSlicer's own "0.20mm QUALITY @MK3" print settings, "Prusament PLA" and the
"Original Prusa i3 MK3S & MK3S+" printer, read from the vendor bundle the package installs and
flattened (each section's `inherits` resolved), with the bed and height set to the chop's printer.
Its support threshold is 50° from horizontal: faces leaning more than 40° from vertical get
support, and so do bridges (dont_support_bridges = 0)."""

import configparser
import os
import re
import shutil
import subprocess
import tempfile

VENDOR_BUNDLE = "/usr/share/PrusaSlicer/profiles/PrusaResearch.ini"
PRESETS = ("print:0.20mm QUALITY @MK3", "filament:Prusament PLA",
           "printer:Original Prusa i3 MK3S & MK3S+")
# Keys that describe a preset in the bundle, not a setting the slicer takes.
_META = {"inherits", "compatible_printers", "compatible_printers_condition",
         "compatible_prints", "compatible_prints_condition", "renamed_from", "alias",
         "printer_model", "printer_variant", "default_print_profile", "default_filament_profile"}


def available():
    """Why the judge cannot run here, or None when it can."""
    if not shutil.which("prusa-slicer"):
        return "prusa-slicer is not installed (apt-get install prusa-slicer)"
    if not os.path.isfile(VENDOR_BUNDLE):
        return f"PrusaSlicer's vendor profiles are not at {VENDOR_BUNDLE}"
    missing = [name for name in PRESETS if name not in _bundle(VENDOR_BUNDLE)]
    if missing:
        return f"{VENDOR_BUNDLE} has no {', '.join(missing)} (another PrusaSlicer release)"
    return None


def _bundle(path):
    ini = configparser.RawConfigParser(strict=False, interpolation=None)
    ini.optionxform = str
    with open(path, encoding="utf-8") as f:
        ini.read_file(f)
    return ini


def profile(printer_mm, bundle=VENDOR_BUNDLE):
    """{setting: value} of the stock PLA profile (PRESETS, flattened) on a printer of
    ``printer_mm`` (x, y, z)."""
    ini = _bundle(bundle)

    def flat(name):
        section = dict(ini[name])
        settings = {}
        for parent in filter(None, (p.strip() for p in section.get("inherits", "").split(";"))):
            kind = name.split(":", 1)[0]
            settings.update(flat(f"{kind}:{parent}"))
        settings.update(section)
        return settings

    settings = {}
    for name in PRESETS:
        settings.update(flat(name))
    for key in _META:
        settings.pop(key, None)
    x, y, z = (float(v) for v in printer_mm)
    settings.update(bed_shape=f"0x0,{x:g}x0,{x:g}x{y:g},0x{y:g}", max_print_height=f"{z:g}",
                    bed_custom_texture="", bed_custom_model="", thumbnails="")
    return settings


def write_profile(path, printer_mm):
    with open(path, "w", encoding="utf-8") as f:
        for key, value in sorted(profile(printer_mm).items()):
            f.write(f"{key} = {value}\n")
    return path


class SliceError(RuntimeError):
    """PrusaSlicer refused the plate; the message is its own last line."""


def slice_plate(plate, printer_mm, supports=True, workdir=None):
    """Slice ``plate`` (a .3mf or .stl) and return what its G-code says (see gcode_summary).
    Raises SliceError with PrusaSlicer's reason when it will not slice it (a piece that does not
    sit on the bed slices only with supports)."""
    with tempfile.TemporaryDirectory(dir=workdir) as folder:
        config = write_profile(os.path.join(folder, "profile.ini"), printer_mm)
        gcode = os.path.join(folder, "plate.gcode")
        command = ["prusa-slicer", "--export-gcode", "--load", config, "--output", gcode]
        command += ["--support-material"] if supports else []
        done = subprocess.run(command + [plate], capture_output=True, text=True)
        if done.returncode or not os.path.isfile(gcode):
            lines = [line for line in (done.stderr + done.stdout).splitlines()
                     if line.strip() and "[trace]" not in line and "[debug]" not in line]
            raise SliceError(lines[-1] if lines else f"exit {done.returncode}")
        return gcode_summary(gcode)


_TIME = re.compile(r"(?:(\d+)d\s*)?(?:(\d+)h\s*)?(?:(\d+)m\s*)?(?:(\d+)s)?")


def _hours(text):
    days, hours, minutes, seconds = (int(v or 0) for v in _TIME.fullmatch(text.strip()).groups())
    return days * 24 + hours + minutes / 60 + seconds / 3600


def gcode_summary(path):
    """{"hours", "filament_m", "support_m", "support_share"} of a PrusaSlicer G-code file: the
    time and filament its closing comments state, and the filament extruded while the G-code's
    ;TYPE: said support material (or its interface), summed from the moves that extrude (travel
    and retraction excluded), as a share of all extruded."""
    relative, position, kind = False, 0.0, None
    by_kind, stated = {}, {}
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith(";TYPE:"):
                kind = line[6:].strip()
            elif line.startswith("M83"):
                relative = True
            elif line.startswith("M82"):
                relative = False
            elif line.startswith("G92"):
                found = re.search(r"\bE(-?[\d.]+)", line)
                if found:
                    position = float(found.group(1))
            elif line.startswith(("G1 ", "G0 ")):
                found = re.search(r"\bE(-?[\d.]+)", line)
                if found:
                    value = float(found.group(1))
                    step = value if relative else value - position
                    position = position if relative else value
                    if step > 0 and re.search(r"\s[XY]-?[\d.]", line):
                        by_kind[kind] = by_kind.get(kind, 0.0) + step
            elif line.startswith("; filament used [mm] ="):
                stated["filament_m"] = float(line.split("=")[1]) / 1000
            elif line.startswith("; estimated printing time (normal mode) ="):
                stated["hours"] = _hours(line.split("=")[1])
    extruded = sum(by_kind.values())
    support = sum(v for k, v in by_kind.items() if k and k.startswith("Support material"))
    return {"hours": stated.get("hours"), "filament_m": stated.get("filament_m"),
            "support_m": support / 1000, "support_share": support / extruded if extruded else 0.0}
