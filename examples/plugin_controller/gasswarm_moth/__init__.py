"""gasswarm-moth: an example gasswarm plugin (docs/plugins.md)."""
