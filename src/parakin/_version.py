"""The version of parakin (follows CHANGELOG.md; pyproject.toml reads it)."""

__version__ = "0.3.0"
