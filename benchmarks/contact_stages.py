"""How far each of a Taylor step's contact screens takes it: counts per stage, from an instrumented copy.

    python benchmarks/contact_stages.py [--cells NAME ...] [--out DIR]

A Taylor step's contact work (``loop._scan_contact``, ``rocksweep.kernel.contact``) passes through
stages: the curvature screen (``contact.step_needs_scan``), the ends check
(``contact.ends_near_extremes``, which sends a step to the series at once), the low-order screen
(``contact.low_orders_clear_step``), the series screen (``contact.series_clears_step``) and the
scan (``contact.scan_step``). A copy of the loop (``kernel_ablation.kernel_copy``, numba cache off)
and of ``contact.py`` count the steps at each stage, why a screen kept a step (N or |F|/N), and,
of the scanned steps, how many changed the running minimum of N, the running maximum of |F|/N,
or found N = 0. The counters are an array of this process's, bumped from the compiled code
through its address (``_bump``); the copy computes what the kernel computes, so its runs take the
kernel's steps (the script checks the run's step count and extremes against the kernel's).

The cells are ``kernel_profile.py``'s (its run: rtol 1e-10, atol 1e-12, strobes over the last quarter).
Printed and written (``contact_stages.json``).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from numba import types
from numba.extending import intrinsic

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from kernel_ablation import KERNEL, kernel_copy  # noqa: E402
from kernel_profile import CELLS, OMEGA, PSI  # noqa: E402

from rocksweep.cell import cell_run, parameter_vector  # noqa: E402
from rocksweep.kernel import loop as kernel  # noqa: E402

# the counters, by index (what the copy bumps)
NAMES = (
    "taylor steps screened",                          # 0
    "kept by the curvature screen",                   # 1
    "  of which kept for N (N could reach 0 or a new min)",  # 2
    "  of which kept for |F|/N only",                 # 3
    "ends near an extreme (series at once)",          # 4
    "low-order screen run",                           # 5
    "  cleared by its coefficient bounds",            # 6
    "  cleared with a sharp bound",                   # 7
    "  not cleared: N",                               # 8
    "  not cleared: |F|/N",                           # 9
    "series built",                                   # 10
    "cleared by the series screen",                   # 11
    "scanned",                                        # 12
    "  scanned: new min N",                           # 13
    "  scanned: new max |F|/N",                       # 14
    "  scanned: N = 0 found",                         # 15
    "  scanned: nothing changed",                     # 16
    "  scanned after the ends check: nothing changed",  # 17
    "  series built after the ends check",           # 18
    "  series screen cleared after the ends check",  # 19
    "ends check: N end near min",                     # 20
)
COUNTS = np.zeros(len(NAMES), np.int64)
ADDRESS = COUNTS.ctypes.data


@intrinsic
def _bump(typingctx, address, index):
    """COUNTS[index] += 1 through the array's address (no array object in the compiled code)."""
    signature = types.void(types.int64, types.int64)

    def codegen(context, builder, sig, args):
        pointer = builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int64)))
        slot = builder.gep(pointer, [args[1]])
        builder.store(builder.add(builder.load(slot), context.get_constant(types.int64, 1)), slot)
        return context.get_dummy_value()

    return signature, codegen


def bump(index):
    return f"_counts._bump(_counts.ADDRESS, {index})"


LOOP_OLD_START = "    if not contact.step_needs_scan(m.normal_start, m.friction_start, s.normal_end, s.friction_end, span,"
LOOP_OLD_END = "    else:\n        if not s.have_poly:"
LOOP_NEW = f"""    if taylor_step:
        {bump(0)}
    if not contact.step_needs_scan(m.normal_start, m.friction_start, s.normal_end, s.friction_end, span,
                                   curv_normal, curv_friction, force_extremes):
        return
    near = False
    if taylor_step:
        {bump(1)}
        n_low_c = min(m.normal_start, s.normal_end) - curv_normal * span * span / 8.0
        if n_low_c <= 0.0 or n_low_c < force_extremes[0]:
            {bump(2)}
        else:
            {bump(3)}
        near = contact.ends_near_extremes(m.normal_start, m.friction_start, s.normal_end, s.friction_end,
                                          force_extremes)
        if near:
            {bump(4)}
            n_end_low = min(m.normal_start, s.normal_end)
            if n_end_low <= 0.0 or n_end_low - force_extremes[0] <= contact.NEAR_EXTREME * abs(force_extremes[0]):
                {bump(20)}
        else:
            {bump(5)}
        if (not near
                and contact.low_orders_clear_step(series_rows, side, par, run.order, h, s.x_stop, force_low,
                                                  force_extremes)):
            return  # the series' low orders and a bound on the rest prove the scan would change nothing
        {bump(10)}
        if near:
            {bump(18)}
        # the forces' own series: the scan reads polynomials, with their own curvature bounds
        taylor.force_series(series_rows, side, par, run.order, h, force_poly)
        if contact.series_clears_step(force_poly, s.x_stop, force_extremes):
            {bump(11)}
            if near:
                {bump(19)}
            return  # the series' bounds prove the scan would change nothing
        {bump(12)}
        before_n = force_extremes[0]
        before_r = force_extremes[1]
        x_lost = contact.scan_step(force_poly, m.tau, h, s.x_stop, side, par,
                                   polynomial.curvature_bound(force_poly, 0, s.x_stop) / h ** 2,
                                   polynomial.curvature_bound(force_poly, 1, s.x_stop) / h ** 2,
                                   force_extremes, contact.FROM_FORCE_SERIES, scan_samples)
        changed = False
        if force_extremes[0] != before_n:
            {bump(13)}
            changed = True
        if force_extremes[1] != before_r:
            {bump(14)}
            changed = True
        if x_lost >= 0.0:
            {bump(15)}
            changed = True
        if not changed:
            {bump(16)}
            if near:
                {bump(17)}
"""
# inside the copy of contact.low_orders_clear_step: which of its returns
CONTACT_CUTS = (
    ("""    if not (n_low > TINY_NORMAL and n_low >= extremes[0]):
        n_low = polynomial.minimum_bound(low, NORMAL, 1.0, x_before, x_bound) - n_margin
        if not (n_low > TINY_NORMAL and n_low >= extremes[0]):
            return False
        sharp = True""",
     f"""    if not (n_low > TINY_NORMAL and n_low >= extremes[0]):
        n_low = polynomial.minimum_bound(low, NORMAL, 1.0, x_before, x_bound) - n_margin
        if not (n_low > TINY_NORMAL and n_low >= extremes[0]):
            {bump(8)}
            return False
        sharp = True"""),
    ("""    if (f_sum + polynomial.ROUNDING_SLACK * f_sum + f_margin) / n_low <= extremes[1]:
        return True""",
     f"""    if (f_sum + polynomial.ROUNDING_SLACK * f_sum + f_margin) / n_low <= extremes[1]:
        if sharp:
            {bump(7)}
        else:
            {bump(6)}
        return True"""),
    ("""    if f_high / n_low <= extremes[1]:
        return True
    if sharp:
        return False""",
     f"""    if f_high / n_low <= extremes[1]:
        {bump(7)}
        return True
    if sharp:
        {bump(9)}
        return False"""),
    ("""    n_low = polynomial.minimum_bound(low, NORMAL, 1.0, x_before, x_bound) - n_margin
    return n_low > TINY_NORMAL and f_high / n_low <= extremes[1]""",
     f"""    n_low = polynomial.minimum_bound(low, NORMAL, 1.0, x_before, x_bound) - n_margin
    if n_low > TINY_NORMAL and f_high / n_low <= extremes[1]:
        {bump(7)}
        return True
    {bump(9)}
    return False"""),
)
IMPORT = "import numpy as np\n"


def _replace_once(text: str, old: str, new: str, where: str) -> str:
    if text.count(old) != 1:
        raise SystemExit(f"contact_stages: a block is not in {where} exactly once: {old[:60]!r}")
    return text.replace(old, new)


def build(folder: Path):
    """The instrumented loop, importing the instrumented copy of contact.py."""
    sys.modules["_counts"] = sys.modules[__name__]
    contact_text = (KERNEL / "contact.py").read_text().replace("cache=True", "cache=False")
    contact_text = _replace_once(contact_text, IMPORT, IMPORT + "import _counts\n", "contact.py")
    start = contact_text.index("def low_orders_clear_step(")
    end = contact_text.index("\n\n\n", start)
    function = contact_text[start:end]
    for old, new in CONTACT_CUTS:
        function = _replace_once(function, old, new, "contact.low_orders_clear_step")
    contact_text = contact_text[:start] + function + contact_text[end:]
    (folder / "stages_contact.py").write_text(contact_text)
    loop_text = (KERNEL / "loop.py").read_text()
    start = loop_text.index(LOOP_OLD_START)
    end = loop_text.index(LOOP_OLD_END, start)
    old_block = loop_text[start:end]
    return kernel_copy(folder, "stages_loop", [("loop.py", IMPORT, IMPORT + "import _counts\n"),
                                               ("loop.py", old_block, LOOP_NEW)],
                       others={"contact": "stages_contact"})


def run(function, cell):
    A_h, A_v, e, theta0, dtheta0, t_end = cell
    par = parameter_vector(A_h, A_v, e, OMEGA, OMEGA, 0.0, 0.0, PSI)
    strobes = np.arange(0.75 * t_end, t_end, 2 * math.pi / OMEGA)
    _, record = cell_run(par, method="taylor", rtol=1e-10, atol=1e-12).from_state(
        0.0, (theta0, dtheta0), t_end, strobes=strobes, kernel_function=function)
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--cells", nargs="+", default=list(CELLS), choices=list(CELLS))
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        module = build(Path(tmp))
        for name in args.cells:
            COUNTS[:] = 0
            record = run(module.simulate_cell, CELLS[name])
            counts = COUNTS.copy()
            reference = run(kernel.simulate_cell, CELLS[name])
            same = all(record[k] == reference[k] for k in ("n_steps", "min_normal_force", "mu_required"))
            print(f"{name}: {int(record['n_steps'])} steps; min N {record['min_normal_force']!r}, "
                  f"max |F|/N {record['mu_required']!r}; the kernel's to the bit: {same}")
            for label, count in zip(NAMES, counts):
                print(f"  {label:52} {count:8d}")
            rows[name] = dict(steps=int(record["n_steps"]), same_as_kernel=bool(same),
                              counts=dict(zip(NAMES, map(int, counts))))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "contact_stages.json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {args.out / 'contact_stages.json'}")


if __name__ == "__main__":
    main()
