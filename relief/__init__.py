"""Photo2Relief: photographs of people to digital bas-reliefs."""

__version__ = "0.1.0"
