"""The bottom layer: values and math that every other layer shares (numpy, and pymap3d for the
geodetic frame). Imports nothing else from gasswarm."""
