"""Write ``bit_exact_a895541.npz``: the outputs of the cases of tests/bit_exact_cases.py as
commit a895541 (main before drilling, issue 19) computes them; tests/test_bit_exact.py checks
that the model with the rock fixed and the top fixed computes the same bits. Made on the
project's machine with the venv of the tree (numpy, scipy, numba of make venv) by:

    git archive a895541 | tar -x -C /tmp/a895541
    .venv/bin/python tests/data/make_bit_exact.py /tmp/a895541

(the tree is imported beside this one as in ``drillstring-sim bench --compare``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from bit_exact_cases import CASES, run_case  # noqa: E402

from drillstring_sim.bench import compare as bench_compare  # noqa: E402


def main(tree: str) -> None:
    bench_compare.import_other(tree)
    data = {}
    for case in CASES:
        res = run_case(bench_compare.OTHER_PACKAGE, case)
        data[f"{case}:fields"] = res["fields"]
        data[f"{case}:values"] = res["values"]
        print(case, res["values"].shape)
    out = HERE / "bit_exact_a895541.npz"
    np.savez_compressed(out, **data)
    print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main(sys.argv[1])
