"""File formats, one module per format; TSPLIB / CVRPLIB instances and tours are :mod:`.tsplib`."""

from .tsplib import read, read_tour, write

__all__ = ["read", "read_tour", "write"]
