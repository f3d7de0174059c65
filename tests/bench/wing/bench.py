"""Times a deployment of each model with scipy.integrate.solve_ivp (RK45, the same rtol/atol,
max step and events as the crate, from the shipped config/wing.yaml) and compares with the
crate's timings measured in the same run by the `bench` example.

Usage: python tests/bench/wing/bench.py RUST_BENCH_JSON [UNITS]
"""

import json
import pathlib
import platform
import statistics
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "wing"))
import wing_ref as W  # noqa: E402


def main():
    rust = json.loads(pathlib.Path(sys.argv[1]).read_text())
    units = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    p = W.load_params()
    sim = p["simulation"]
    print(f"wing deployment benchmark: {units} units, locks on, rtol={sim['rtol']:g} atol={sim['atol']:g}, "
          f"max step {sim['max_step_s']:g} s")
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''}, "
          f"python {platform.python_version()}")
    rows = []
    for model in ["paper-chain", "nonlinear", "coupled"]:
        times = []
        res = None
        start = time.perf_counter()
        while time.perf_counter() - start < 3.0 or len(times) < 3:
            t0 = time.perf_counter()
            res = W.simulate(p, model, units)
            times.append(time.perf_counter() - t0)
        py = statistics.median(times)
        r = rust[model]
        dt = max(abs(a - b) for a, b in zip(r["lock_times_s"], res.lock_time))
        rows.append((model, r["median_s"], r["runs"], r["steps"], r["rhs_evaluations"], py, len(times), res.nfev, dt))
    print()
    print(f"{'model':<12} {'crate [ms]':>11} {'runs':>6} {'steps':>6} {'rhs':>6} | {'solve_ivp [ms]':>14} {'runs':>5} "
          f"{'rhs':>6} | {'ratio':>8} | {'max |dt_lock|':>13}")
    for model, rs, rn, st, rf, py, pn, pf, dt in rows:
        print(f"{model:<12} {rs * 1e3:11.3f} {rn:6d} {st:6d} {rf:6d} | {py * 1e3:14.1f} {pn:5d} {pf:6d} | "
              f"{py / rs:7.0f}x | {dt:13.2e} s")
    print()
    print(f"Deployment::sample_into (coupled, {units} units): {rust['sample_coupled_s'] * 1e9:.0f} ns per sample")
    print("ratio = solve_ivp median / crate median (wall time of one complete deployment, events included);")
    print("rhs = right-hand-side evaluations (solve_ivp's count excludes its event-function calls).")


if __name__ == "__main__":
    main()
