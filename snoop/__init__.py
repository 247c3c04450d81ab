"""snoop: automatic blunder detection (data snooping, Fehlersuche) in least-squares
block adjustments: read case -> build model -> adjust -> test -> decide -> report."""
__version__ = "0.1.0"
