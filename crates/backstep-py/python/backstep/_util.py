"""Helpers the native module calls: numpy values inside a config mapping as JSON."""

import json


def _plain(obj):
    # numpy arrays and numpy scalars (float32, int64, bool_) become lists and Python numbers.
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"config values must be numbers, strings, lists or mappings, not {type(obj).__name__}")


def to_json(config):
    """``config`` as JSON text, numpy arrays and scalars included."""
    return json.dumps(config, default=_plain)
