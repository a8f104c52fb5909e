"""The ``huggingface`` schema metadata of LeRobot data files: the ``datasets`` Features of the
columns, as JSON, under the parquet schema metadata key ``huggingface``.

``datasets`` (and LeRobot's writer, which goes through it) stores ``{"info": {"features":
Features.to_dict()}}`` there; ``datasets.load_dataset("parquet", ...)`` reads it back, so the
camera column decodes to images (``Image``) instead of ``{bytes, path}`` structs. The mapping
is LeRobot's (``get_hf_features_from_features``): ``image`` -> ``Image``, shape [1] ->
``Value(dtype)``, shape [n] -> ``List(Value(dtype), length=n)`` (what ``datasets`` 4 and later
write for LeRobot's ``Sequence(length=n)``); video features are not parquet columns.
Written here without importing ``datasets`` (the export does not need it).
"""

from __future__ import annotations

import json
from typing import Any

from tubeaug.errors import require

KEY = "huggingface"


def hf_feature(name: str, ft: dict[str, Any]) -> dict[str, Any]:
    """One LeRobot feature (``meta/info.json`` entry) as ``datasets``' ``to_dict`` writes it."""
    if ft["dtype"] == "image":
        return {"_type": "Image"}
    shape = list(ft["shape"])
    require(len(shape) == 1, name, f"only 1-D features are exported, got shape {shape}")
    value = {"dtype": ft["dtype"], "_type": "Value"}
    if shape == [1]:
        return value
    return {"feature": value, "length": shape[0], "_type": "List"}


def hf_metadata(feats: dict[str, dict[str, Any]], columns: list[str]) -> dict[bytes, bytes]:
    """The schema metadata of a data file with ``columns`` (in file order), all in ``feats``."""
    features = {name: hf_feature(name, feats[name]) for name in columns}
    return {KEY.encode(): json.dumps({"info": {"features": features}}).encode()}
