"""rtaa: mission-level runtime assurance for autonomous driving."""

__version__ = "0.1.0"
