"""Text templates shipped with studkit (the dataset card), read with importlib.resources."""
