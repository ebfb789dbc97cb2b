"""Render one sheet of a woodwork cut list as docs/cutlist-sheet.png.

Writes the DXF with scissorfab, prints it to PDF with LibreCAD (headless) and turns the
PDF into a PNG with pdftoppm, as a user checking the file before cutting would:

    python docs/make_cutlist_sheet.py [STRUCTURE.json]

Needs the Debian packages librecad and poppler-utils.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from scissorfab.fab.params import FabricationParams
from scissorfab.fab.wood.wood import write_wood_outputs
from scissorfab.atomic import write_bytes
from scissorfab.io.structure_file import read_structure

DOCS = Path(__file__).resolve().parent
DEFAULT = DOCS.parent / "designs" / "straight-ring.structure.json"


def main(argv) -> int:
    source = Path(argv[0]) if argv else DEFAULT
    structure = read_structure(source)
    params = FabricationParams.from_mapping({"process": "wood", "sheet": [300.0, 120.0],
                                             "kerf": 0.2, "spacing": 3.0})
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dxf = write_wood_outputs(structure, params, tmp, name=source.name.split(".")[0])[0]
        env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
        subprocess.run(["librecad", "dxf2pdf", "-a", "-t", str(tmp), str(dxf)], env=env,
                       check=True, capture_output=True, timeout=120)
        subprocess.run(["pdftoppm", "-png", "-r", "110", "-singlefile", str(tmp / "cutlist.pdf"),
                        str(tmp / "sheet")], check=True, timeout=120)
        out = write_bytes(DOCS / "cutlist-sheet.png", (tmp / "sheet.png").read_bytes())
    print(f"wrote {out} from {source}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
