"""Experiment grids (``grid``) run as Ray tasks (``runner``): ``srl sweep experiment=<grid>``."""
