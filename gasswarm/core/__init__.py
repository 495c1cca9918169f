"""The bottom layer: values and math that every other layer shares (numpy; the geodetic frame in
closed form, checked against pymap3d). Imports nothing else from gasswarm."""
