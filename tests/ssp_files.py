"""SSP files written by hand for the SSP tests (never by the exporter, whose output they check):
an SSD text from its parts, and the folder or ``.ssp`` archive around it with the FMUs copied in."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

HEAD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="{version}" name="{name}">
"""
TAIL = "</ssd:SystemStructureDescription>\n"


def connector(name: str, kind: str, unit: str | None = None, kind_type: str = "Real") -> str:
    unit_attr = f' unit="{unit}"' if unit else ""
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:{kind_type}{unit_attr}/></ssd:Connector>'


def _parameters(values: dict[str, float | int | bool | str], indent: str) -> str:
    """ssv:Parameter rows: Real for floats, Integer for ints, Boolean for bools, String for strings."""
    rows = []
    for k, v in values.items():
        kind = ("Boolean" if isinstance(v, bool) else "Integer" if isinstance(v, int)
                else "String" if isinstance(v, str) else "Real")
        text = ("true" if v else "false") if isinstance(v, bool) else v if isinstance(v, str) else repr(v)
        rows.append(f'{indent}<ssv:Parameter name="{k}"><ssv:{kind} value="{text}"/></ssv:Parameter>')
    return "\n".join(rows)


def ssv(values: dict[str, float | int | bool | str], name: str = "set") -> str:
    """An .ssv file's text (types as in _parameters)."""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
            f'version="1.0" name="{name}">\n    <ssv:Parameters>\n' + _parameters(values, "      ")
            + "\n    </ssv:Parameters>\n</ssv:ParameterSet>\n")


def inline_parameters(values: dict[str, float | int | bool | str], name: str) -> str:
    """An element's ssd:ParameterBindings with the values inline (ssd:ParameterValues), a line per
    element and per value, as a hand-written SSD lays them out."""
    return ("<ssd:ParameterBindings>\n  <ssd:ParameterBinding>\n    <ssd:ParameterValues>\n"
            f'      <ssv:ParameterSet version="1.0" name="{name}">\n        <ssv:Parameters>\n'
            + _parameters(values, "          ")
            + "\n        </ssv:Parameters>\n      </ssv:ParameterSet>\n    </ssd:ParameterValues>\n"
            "  </ssd:ParameterBinding>\n</ssd:ParameterBindings>")


def ssd(body: str, version: str = "1.0", name: str = "handmade") -> str:
    return HEAD.format(version=version, name=name) + body + TAIL


def write_folder(folder: Path, ssd_text: str, fmus: dict[str, Path], files: dict[str, str] | None = None) -> Path:
    """An unpacked SSP: SystemStructure.ssd, ``fmus`` (archive name -> file) and text ``files``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "SystemStructure.ssd").write_text(ssd_text)
    for arc, src in fmus.items():
        (folder / arc).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, folder / arc)
    for arc, text in (files or {}).items():
        (folder / arc).parent.mkdir(parents=True, exist_ok=True)
        (folder / arc).write_text(text)
    return folder


def zip_folder(folder: Path, archive: Path) -> Path:
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
    return archive
