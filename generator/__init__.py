"""attitude-nmpc: a stabilizing NMPC attitude controller, designed in Python, generated as C."""
__version__ = "0.3.0.dev0"
