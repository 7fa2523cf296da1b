"""``benchmarks/kernel_profile.py``'s parts on a small function of their own (the kernel's fresh
compile would cost a minute): the names it reads out of numba's symbols, the perf map it writes,
and, where perf can sample this machine's CPU clock, the shares it reads back from perf's report.
"""
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from numba import njit

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import kernel_profile  # noqa: E402


def _perf_samples_cpu_clock() -> bool:
    if shutil.which("perf") is None:
        return False
    done = subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-o", "/dev/null", "true"],
                          capture_output=True, text=True)
    return done.returncode == 0


def test_numba_symbols_read_as_module_and_function():
    mangled = ("_ZN9rocksweep6kernel6taylor6seriesB3v76B68c8tJTIeFIjxB2IKSgI4CrvQClYb5wBbdC9Xqyfl5JUWJySXqOgr"
               "qRcBUU5yfrF6rqQkAEd5ArrayIdLi1E1C7mutable7alignedE")
    assert kernel_profile._short_name(mangled).startswith("rocksweep.kernel.taylor.series")
    assert kernel_profile._short_name("cfunc." + mangled).startswith("rocksweep.kernel.taylor.series")
    assert kernel_profile._short_name("__sincos_fma") == "__sincos_fma"


def test_the_map_lists_every_function_at_its_address(tmp_path, monkeypatch):
    @njit(cache=False)
    def inner(x):
        return x * x + 1.0

    @njit(cache=False)
    def outer(n):
        total = 0.0
        for i in range(n):
            total += inner(i * 0.5)
        return total

    outer(3)
    count = kernel_profile.write_perf_map(outer)
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    try:
        lines = [line.split(" ", 2) for line in path.read_text().splitlines()]
    finally:
        path.unlink()
    assert len(lines) == count > 0
    starts = [int(start, 16) for start, _, _ in lines]
    assert starts == sorted(starts) and all(int(size, 16) > 0 for _, size, _ in lines)
    library = outer.overloads[outer.signatures[0]].library
    names = {name for _, _, name in lines}
    assert any("test_the_map_lists_every_function_at_its_address" in name and "outer" in name for name in names)
    outer_symbol = outer.overloads[outer.signatures[0]].fndesc.mangled_name
    assert f"{library.get_pointer_to_function(outer_symbol):x}" in {start for start, _, _ in lines}


@pytest.mark.skipif(not _perf_samples_cpu_clock(), reason="perf cannot sample the CPU clock here")
def test_perf_samples_a_jitted_loop_and_the_report_names_it(tmp_path):
    script = tmp_path / "spin.py"
    script.write_text(textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(BENCHMARKS)!r})
        from numba import njit
        import kernel_profile

        @njit(cache=False)
        def spin_the_loop(n):
            total = 0.0
            for i in range(n):
                total += (i * 0.5) ** 0.5
            return total

        spin_the_loop(10)
        kernel_profile.write_perf_map(spin_the_loop)
        start = time.process_time()
        while time.process_time() - start < 1.5:
            spin_the_loop(100_000)
        import os
        print(os.getpid())  # the test removes this process's map once perf's report has read it
    """))
    data = tmp_path / "perf.data"
    done = subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "999", "-o", str(data), sys.executable,
                           str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    pid = done.stdout.strip().splitlines()[-1]
    try:
        total, kernel, rows = kernel_profile.shares(data)
    finally:
        Path(f"/tmp/perf-{pid}.map").unlink(missing_ok=True)
    assert 0 < kernel <= total
    # the loop is the JIT'd code's time, or libm's pow that it calls: one of them leads, named
    named = {function for _, function, _ in rows[:3]}
    assert any("spin_the_loop" in name for name in named), rows[:5]
    assert sum(n for w, f, n in rows if "spin_the_loop" in f) > 0.2 * kernel


def test_every_function_falls_in_one_part_and_the_parts_add_up():
    functions = [dict(where="kernel", function=name, samples=1, share=share) for name, share in [
        ("taylor.series", 0.3), ("taylor.force_series_low", 0.1), ("taylor._force_order", 0.05),
        ("polynomial.minimum_bound", 0.05), ("polynomial.value_bounds", 0.1), ("loop._close_step", 0.05),
        ("loop.simulate_cell", 0.1), ("impact.chatter_completes", 0.05), ("mystery", 0.05)]]
    functions.append(dict(where="libm", function="__sincos_fma", samples=1, share=0.15))
    shares = kernel_profile.group_shares(functions)
    assert abs(sum(shares.values()) - 1.0) < 1e-12
    assert abs(shares["contact: screens, force series, scans"] - 0.2) < 1e-12
    assert abs(shares["the state's series and its polynomial"] - 0.3) < 1e-12
    assert abs(shares["events on the step: bounds, roots, peaks, samples"] - 0.15) < 1e-12
    assert abs(shares["the loop and its impacts"] - 0.15) < 1e-12
    assert shares[kernel_profile.LIBM] == 0.15 and shares["other"] == 0.05
