"""The package's log in FreeCAD's Report view: a logging handler on the "ChopperWorkbench" logger,
installed once when FreeCAD's GUI starts (InitGui.py). Debug records go to FreeCAD's log level,
which the Report view shows only when asked to (Preferences > General > Output window)."""

import logging

PACKAGE_LOGGER = "ChopperWorkbench"


class ReportViewHandler(logging.Handler):
    """Each record as one "Chopper: …" line in the Report view, at FreeCAD's matching level."""

    def __init__(self):
        super().__init__()
        self.setFormatter(logging.Formatter("Chopper: %(message)s"))

    def emit(self, record):
        try:
            import FreeCAD
            console = FreeCAD.Console
            if record.levelno >= logging.ERROR:
                write = console.PrintError
            elif record.levelno >= logging.WARNING:
                write = console.PrintWarning
            elif record.levelno >= logging.INFO:
                write = console.PrintMessage
            else:
                write = console.PrintLog
            write(self.format(record) + "\n")
        except Exception:       # logging's own way: say so on stderr, never raise into the caller
            self.handleError(record)


def install():
    """Send the package's records, debug detail included, to the Report view (once: a second
    call changes nothing)."""
    log = logging.getLogger(PACKAGE_LOGGER)
    if not any(isinstance(h, ReportViewHandler) for h in log.handlers):
        log.addHandler(ReportViewHandler())
        log.setLevel(logging.DEBUG)
