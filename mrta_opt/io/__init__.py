"""File formats, one module per format; TSPLIB / CVRPLIB instances and tours are :mod:`.tsplib`."""

from .tsplib import read, read_tour, write, write_points

__all__ = ["read", "read_tour", "write", "write_points"]
