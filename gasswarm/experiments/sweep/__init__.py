"""`gasswarm sweep CONFIG`: a grid or a search over a training config's fields on Ray Tune."""
