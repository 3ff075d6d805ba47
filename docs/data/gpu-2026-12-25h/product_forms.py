"""benchmarks/mjx_step.py with the written-out products changed (studies of the third GPU call and
after, PLAN.md): ``--form reduce`` sums the contracted axis with one ``jnp.sum`` (a reduction),
``--form leading`` moves it to the front and adds whole leading slices (the library's form adds
slices of the last axis); ``--max-product K`` writes out only contractions over at most K elements
(the library's limit is 8), leaving larger ones, such as the mass matrix's contraction over 6, to
XLA's dot. (The sixth call's ``--indexing``, written-out gathers, is part of ``linalg="all"``
since; the option went with it.) Every other argument goes to mjx_step.py.

    python docs/data/gpu-2026-12-25h/product_forms.py --form reduce --preset paper --variants forward+all ...
    python docs/data/gpu-2026-12-25h/product_forms.py --max-product 3 --preset paper --variants forward+all ...
"""
import math
import sys
from pathlib import Path

import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
from transmpc_mjx.plants import small_linalg  # noqa: E402

FORMS = {
    "reduce": lambda lhs, rhs, count: jnp.sum(lhs * rhs, axis=-1),
    "leading": lambda lhs, rhs, count: sum(a * b for a, b in zip(jnp.moveaxis(lhs, -1, 0), jnp.moveaxis(rhs, -1, 0))),
}


def take(flag: str) -> str | None:
    """The value after ``flag`` in sys.argv, removed from it (None if absent)."""
    if flag not in sys.argv:
        return None
    at = sys.argv.index(flag)
    value = sys.argv[at + 1]
    del sys.argv[at:at + 2]
    return value


if __name__ == "__main__":
    form, max_product = take("--form"), take("--max-product")
    if form is not None:
        small_linalg._sum_products = FORMS[form]
    if max_product is not None:
        size = small_linalg._contraction_size
        small_linalg._PRODUCTS[small_linalg.primitives.dot_general_p] = (
            small_linalg.dot_general, lambda *a, **k: size(*a, **k) if size(*a, **k) <= int(max_product) else math.inf)
    import mjx_step

    mjx_step.main()
