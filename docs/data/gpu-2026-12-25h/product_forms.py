"""benchmarks/mjx_step.py with the written-out products summed another way (a study of the third
GPU call, PLAN.md): ``--form reduce`` sums the contracted axis with one ``jnp.sum`` (a reduction),
``--form leading`` moves it to the front and adds whole leading slices; the library's form adds
slices of the last axis. Every other argument goes to mjx_step.py.

    python docs/data/gpu-2026-12-25h/product_forms.py --form reduce --preset paper --variants forward+all ...
"""
import sys
from pathlib import Path

import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
from transmpc_mjx.plants import small_linalg  # noqa: E402

FORMS = {
    "reduce": lambda lhs, rhs, count: jnp.sum(lhs * rhs, axis=-1),
    "leading": lambda lhs, rhs, count: sum(a * b for a, b in zip(jnp.moveaxis(lhs, -1, 0), jnp.moveaxis(rhs, -1, 0))),
}

if __name__ == "__main__":
    form = sys.argv[sys.argv.index("--form") + 1]
    del sys.argv[sys.argv.index("--form"):sys.argv.index("--form") + 2]
    small_linalg._sum_products = FORMS[form]
    import mjx_step

    mjx_step.main()
