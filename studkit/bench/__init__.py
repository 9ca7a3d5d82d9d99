"""The STUD benchmark: models, training, Table I and Algorithm 1 (torch is an optional extra).

Importing this package does not import torch; the modules that train do, on first use, and
raise :class:`studkit.errors.MissingDependencyError` naming the `bench` extra when it is absent.
"""
