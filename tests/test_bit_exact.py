"""Drilling (issue 19) leaves the paper's model as it was: with the rock fixed
(``bit_rock.penetration.model: none``, the default) and the paper's fixed top
(``drawworks.enabled: false``, the default) every scalar output of every period is the one
commit a895541 computed, to the bit; enabling the drawworks without moving the block changes
nothing either.

Two checks: against ``tests/data/bit_exact_a895541.npz`` (made by tests/data/make_bit_exact.py
on the project's machine: LAPACK's choice of kernel for the host CPU is part of the rounding,
so on another CPU model this stored trace can differ in the last bits), and, in the slow suite,
against a895541 itself, extracted from the repository's history and stepped in this process
(``bench --compare``'s import), which holds on any machine.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from bit_exact_cases import CASES, run_case

pytestmark = pytest.mark.timeout(900)

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "data" / "bit_exact_a895541.npz"
COMMIT = "a895541"


def _assert_same(case: str, new: dict[str, np.ndarray], fields, values) -> None:
    fields = list(fields)
    names = list(new["fields"])
    assert set(fields) <= set(names), set(fields) - set(names)
    mine = new["values"][:, [names.index(f) for f in fields]]
    assert mine.shape == values.shape
    for j, f in enumerate(fields):
        np.testing.assert_array_equal(mine[:, j], values[:, j], err_msg=f"{case}: {f}")


@pytest.mark.parametrize("case", list(CASES))
def test_rock_and_top_fixed_give_the_bits_of_a895541(case: str) -> None:
    ref = np.load(REFERENCE)
    fields, values = ref[f"{case}:fields"], ref[f"{case}:values"]
    _assert_same(case, run_case("drillstring_sim", case), fields, values)
    if case == "default":  # a drawworks that does not move the block: the same bits
        still = run_case("drillstring_sim", case, ("drawworks.enabled=true",))
        _assert_same(case, still, fields, values)


@pytest.mark.slow
def test_against_a895541_stepped_in_this_process(tmp_path: Path) -> None:
    from drillstring_sim.bench import compare as bench_compare

    git = shutil.which("git")
    if git is None:
        pytest.skip("git is not installed")
    repo = HERE.parent
    known = subprocess.run(
        [git, "-C", str(repo), "cat-file", "-e", f"{COMMIT}^{{commit}}"], capture_output=True
    )
    if known.returncode != 0:
        pytest.skip(f"commit {COMMIT} is not in this repository's history (a shallow clone)")
    tree = tmp_path / COMMIT
    tree.mkdir()
    archive = subprocess.run(
        [git, "-C", str(repo), "archive", COMMIT], capture_output=True, check=True
    )
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
    bench_compare.import_other(tree)  # cached per source digest: compiled once per machine
    for case in CASES:
        old = run_case(bench_compare.OTHER_PACKAGE, case)
        _assert_same(case, run_case("drillstring_sim", case), old["fields"], old["values"])
