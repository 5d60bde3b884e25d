"""Write ``model_reference_10m.npz``: a 20 s run of the benchmark configuration (Table 4-6
string, 10 m elements, dt = 1 ms, every effect on) as the model computed it before the speed
work of issue 11. ``tests/test_model_reference.py`` re-runs the same configuration and compares.

The file was produced by this script at commit 9f436eb (main with the full Green-strain axial
energy of issue 9, before the speed work of issue 11 items 1-2; first made at 9b585bb, remade
when issue 9 changed the element energy on purpose):

    .venv/bin/python tests/data/make_model_reference.py

Run it again only when the physics changes on purpose (and say so in the commit message).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from model_reference import run_reference  # noqa: E402


def main() -> None:
    trace = run_reference()
    out = HERE / "model_reference_10m.npz"
    np.savez_compressed(out, **trace)
    print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
