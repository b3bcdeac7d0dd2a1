"""Experiments: the paper's figures and the project's studies, built on the library."""
