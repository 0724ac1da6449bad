"""The version of rpmap (stored in every result file as ``rpmap_version``)."""

__version__ = "0.1.0"
