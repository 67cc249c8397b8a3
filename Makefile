# make demo | make test | make bench — each installs what is missing first (FreeCAD and OpenSCAD from apt,
# a venv with the Python needs), so both work on a fresh Debian 12 / Ubuntu machine.
SHELL := /bin/bash
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# FreeCAD's Python modules are built for the system Python: the venv must use the same one.
SYSTEM_PYTHON ?= /usr/bin/python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: setup system demo test test-freecad1 test-freecad-1.1 bench bench-connectors bench-limits bench-shells bench-openscad bench-print bench-edits bench-speed bench-memory corpus fuzz clean

setup: system $(STAMP)

# OpenSCAD is optional: installed where the distribution has it (Debian 14 has no package); the
# .scad features say how to get it when it is missing, and their tests skip with that reason.
system:
	@if ! command -v freecadcmd >/dev/null || ! command -v xvfb-run >/dev/null \
	    || ! [ -f /usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf ] \
	    || ! $(SYSTEM_PYTHON) -c 'import venv, ensurepip, pip' 2>/dev/null; then \
	  echo "Installing FreeCAD, Xvfb, the labels' font, python3-venv and pip from apt"; \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq freecad-python3 xvfb xauth fonts-dejavu-core python3-venv python3-pip \
	  || DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq freecad xvfb xauth fonts-dejavu-core python3-venv python3-pip; \
	fi
	@if ! command -v prusa-slicer >/dev/null; then \
	  echo "Installing PrusaSlicer from apt (the slicer that judges the plates)"; \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq prusa-slicer >/dev/null 2>&1 \
	  || echo "PrusaSlicer: no package here; the slicing test skips (https://www.prusa3d.com/prusaslicer/)"; \
	fi
	@if ! command -v openscad >/dev/null; then \
	  echo "Installing OpenSCAD from apt"; \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq openscad >/dev/null 2>&1 \
	  || echo "OpenSCAD: no package here; .scad input and output need it (https://openscad.org/downloads.html)"; \
	fi

$(STAMP): pyproject.toml
	$(SYSTEM_PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -e '.[test]'
	touch $(STAMP)

demo: setup
	$(VENV)/bin/chopper chop samples/shelf_bracket.step --printer 200x200x200 --out out/demo --overwrite

# PYTEST_ARGS picks tests, e.g. make test PYTEST_ARGS="tests/test_cad.py -k volume"
test: setup
	$(VENV)/bin/python -m pytest -q -ra $(PYTEST_ARGS)

# The same suite on FreeCAD 1.0 (Python 3.13, OCC 7.8) in a Debian 13 root, and on FreeCAD 1.1
# (Python 3.14, Qt 6) in a Debian 14 root, each built with debootstrap on first use and reused
# after (CHOPPER_ROOT; tools/freecad_root_lane.sh). Needs root.
test-freecad1:
	tools/freecad_root_lane.sh trixie $(PYTEST_ARGS)

test-freecad-1.1:
	tools/freecad_root_lane.sh forky $(PYTEST_ARGS)

bench: setup
	$(VENV)/bin/pip install -q matplotlib
	$(VENV)/bin/python bench/run.py --out bench

# The corpus's CAD cases with default connectors, every peg and socket measured; and the
# annealer alone on 3,000 synthetic sites (the paper's 315,000 iterations).
bench-connectors: setup
	$(VENV)/bin/python bench/connectors.py --out bench
	$(VENV)/bin/python bench/anneal.py

# Time and peak memory (all processes) for a 278,656-triangle mesh and a 996-face STEP solid.
bench-limits: setup
	$(VENV)/bin/python bench/limits.py --out bench

# Thin-walled hollow CAD parts made with FreeCAD (vase, domes, enclosure, tube, open box), each
# chopped at default settings and checked by tools/verify.py (bench/shells.md).
bench-shells: setup
	$(VENV)/bin/python bench/shells.py --out bench

# How the pieces print: the sample bracket and three corpus cases chopped, every plate sliced by
# PrusaSlicer (bench/print.md: hours, filament, support share); BASELINE=COMMIT also measures a
# clone of that commit, side by side. Draws docs/images/assembly_bracket.png (rsvg-convert).
bench-print: setup
	@command -v rsvg-convert >/dev/null || DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq librsvg2-bin
	@if [ -n "$(BASELINE)" ]; then \
	  rm -rf /tmp/chopper-print-baseline && git clone -q . /tmp/chopper-print-baseline \
	  && git -C /tmp/chopper-print-baseline checkout -q $(BASELINE); fi
	$(VENV)/bin/python bench/print.py --out bench $(if $(BASELINE),--checkout /tmp/chopper-print-baseline) $(PRINT_ARGS)

# The OpenSCAD side timed: a .scad chopped (exact and mesh paths), its pieces rendered back from
# chop.scad (bench/openscad.md), and the README's picture of them.
bench-openscad: setup
	$(VENV)/bin/python bench/openscad.py --out bench

# The loop after a chop, headless: Clearance edits, undo and redo on the sample bracket and the
# corpus's SimpleChair (bench/edits.json; BASELINE=edits.json of an earlier commit: edits.md).
bench-edits: setup
	$(VENV)/bin/python bench/edits.py --out bench $(if $(BASELINE),--baseline $(BASELINE))

# A full chop by the command line, stage by stage (bench/speed.md): the sample bracket, SimpleChair
# and NIST FTC-06; BASELINE=COMMIT also measures a clone of that commit and compares.
bench-speed: setup
	@if [ -n "$(BASELINE)" ]; then \
	  rm -rf /tmp/chopper-speed-baseline && git clone -q . /tmp/chopper-speed-baseline \
	  && git -C /tmp/chopper-speed-baseline checkout -q $(BASELINE) \
	  && $(VENV)/bin/python bench/speed.py --out bench --checkout /tmp/chopper-speed-baseline $(SPEED_ARGS); fi
	$(VENV)/bin/python bench/speed.py --out bench $(if $(BASELINE),--baseline bench/speed-baseline.json) $(SPEED_ARGS)

# Memory and search time of one long session: ten chops of the sample bracket in one process and
# in the GUI (bench/memory.md; the GUI / command line search ratio).
bench-memory: setup
	$(VENV)/bin/python bench/memory.py --out bench

# Every corpus case with default settings, each output checked by tools/verify.py
# (bench/corpus.md: case, pieces, connectors, glued sections, verdict, time, peak memory).
corpus: setup
	$(VENV)/bin/python bench/corpus.py --out bench

# Hundreds of random CSG solids chopped and checked (tests/test_fuzz.py runs a few in CI);
# writes fuzz-report.md with the counts tried / chopped / refused / failed.
fuzz: setup
	$(VENV)/bin/python tools/fuzz.py --examples 300 --jobs $$(nproc)

clean:
	rm -rf $(VENV) out
