"""The package's version, in a module of its own: the records that name it (the render key, report.json)
import it from here, never from the package (whose ``__getattr__`` is the Python API)."""

__version__ = "0.1.0"
