"""A drop recording's account of itself as Rerun recording properties: sent, and read back.

The properties (:meth:`samara_mj.sim.about.RecordingAbout.properties`,
:meth:`samara_mj.sim.about.SteadyReference.properties`) are static entities under
``/__properties/<name>`` (``RecordingStream.send_property``, Rerun 0.41), shown by the viewer with
the recording's own information: ``samara`` (the configuration as TOML, the ``--set`` overrides
and their digest, the command line, the versions) and ``steady`` (the steady state the plots'
reference lines show, or the note saying why there is none).
"""
from __future__ import annotations

import os

import rerun as rr
from rerun.chunk import RrdReader

from .about import LIST_FIELDS

#: the entity path the SDK gives recording properties (``/__properties/<name>``)
PROPERTIES = "/__properties"


def send_properties(rec: rr.RecordingStream, properties: dict[str, dict]) -> None:
    """Send recording properties (name -> field -> value) to the recording stream `rec`."""
    for name, fields in properties.items():
        rec.send_property(name, rr.AnyValues(**fields))


def read_about(path) -> dict[str, dict]:
    """The recording properties of the first recording in an ``.rrd`` file: property name ->
    field -> value (a text, a number, or a list of texts); {} when it has none."""
    reader = RrdReader(os.fspath(path))
    stores = reader.recordings()
    if not stores:
        raise ValueError(f"{path}: no recording in the file")
    out: dict[str, dict] = {}
    for chunk in reader.stream(store=stores[0]):
        ent = chunk.entity_path
        if not ent.startswith(PROPERTIES + "/"):
            continue
        rb = chunk.to_record_batch()
        fields = out.setdefault(ent[len(PROPERTIES) + 1:], {})
        for col in rb.schema.names:
            if col.startswith("rerun.controls."):
                continue
            rows = [v for v in rb.column(col).to_pylist() if v is not None]
            if rows:
                v = rows[-1]
                one = isinstance(v, list) and len(v) == 1 and col not in LIST_FIELDS
                fields[col] = v[0] if one else v
    return out
