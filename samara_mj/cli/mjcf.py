"""``samara mjcf``: the MuJoCo model of a configuration (MJCF XML), or its summary (loads MuJoCo's
model builder alone, not the drop)."""
from __future__ import annotations

from samara_mj.core.config import load_params
from samara_mj.core.files import OutputRefused, write_atomic
from samara_mj.mj.model import mjcf_summary, mjcf_xml

from .common import EXIT_OK, BadInput, emit, output_path, write_stdout


def cmd_mjcf(args) -> int:
    params = load_params(args.config, args.overrides)
    xml = mjcf_xml(params)
    if args.output is not None:
        if args.output == "":
            raise BadInput("-o: the path is empty")
        target = output_path(args, args.output, "-o")
        try:
            written = write_atomic(target, xml, flag="-o")
        except OutputRefused as err:
            raise BadInput(str(err)) from None
        if args.json:
            emit(args, {"path": str(written), **mjcf_summary(params, xml)}, "")
    elif args.json:
        emit(args, {"path": None, **mjcf_summary(params, xml), "xml": xml}, "")
    else:
        write_stdout(xml)
    return EXIT_OK


__all__ = ["cmd_mjcf"]
