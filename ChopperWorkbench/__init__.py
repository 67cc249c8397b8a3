import logging

# The package reports through the "ChopperWorkbench" logger tree; the command line (cli.main)
# and the GUI (gui.report_view) add the handlers that show it. Until then nothing is printed.
logging.getLogger(__name__).addHandler(logging.NullHandler())
