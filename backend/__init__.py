"""Stealthnav: preference-based terrain learning for concealed robot navigation."""

__version__ = "0.1.0"
