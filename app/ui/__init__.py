"""Browser UI of narrowspace (viser)."""
