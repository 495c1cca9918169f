"""Experiments that reproduce (and extend) the paper's evaluation, one module each."""
