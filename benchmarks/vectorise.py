"""The Plant's generated equations for 4 plants a call, in AVX2's lanes, beside the scalar ones (not a test).

    python benchmarks/vectorise.py [--groups 50] [--repeat 4000] [--variant NAME]

The plant's generated equations are much of the loop's arithmetic (the right-hand side 5.6 times and the
Jacobian 1.1 times a 1 ms step, docs/core.md).  The core's batched step (``hs_do_step_lanes``) runs them 4 plants
at a time from ``fmus/plant/plant_lanes.c`` (generated beside ``plant_equations.c`` from the same expressions by
:class:`hydroservo.codegen.LanesPrinter`: a relation a mask, a branch a blend of both sides, the primitives of
``hs_plant.h`` in lanes, libm's exp and log lane by lane where a lane needs them).  This benchmark:

* compiles both files as the core library does (its flags, ``-DHS_LIBRARY``) with a harness in one unit;
* takes 4 x ``--groups`` plants drawn by the default robustness spec, each at a state of a BS2 sine loop;
* checks the lanes' results against the scalar ones, and the scalar ones against the installed core's
  ``hs_plant_rhs`` and ``hs_plant_jacobian``, bit for bit, and prints each function's time per plant both ways
  (best of 5 rounds);
* and what the equations alone are of the loop: their time a step both ways, beside the single-run loop's
  CPU a step (the realistic plant under each controller, both references).

The whole batched step (the integrator in lanes too) is measured by ``benchmarks/throughput.py``, in its loops.
"""
from __future__ import annotations

import argparse
import ctypes
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus.plant import REALISTIC, binding  # noqa: E402
from fmus.plant.layout import VARIANTS, variant_index, variant_name  # noqa: E402
from hydroservo import sources  # noqa: E402

#: Right-hand sides and Jacobians a 1 ms step of the in-process BS2 sine loop, counted by breakdown.py (docs/core.md)
RHS_PER_STEP, JACOBIANS_PER_STEP = 5.6, 1.1
LANES = 4

HARNESS = r"""
#include <stdlib.h>
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
enum { NS = HS_N_STATES, NK = HS_PLANT_N_CONSTANTS, NR = HS_PLANT_N_REAL };
/* g groups of 4 plants of one variant: s (4g x NS), r (4g x NR), plant by plant; out: ds and jac both ways
   (4g x ...), plant by plant; seconds: the scalar rhs, the lanes' rhs, the scalar jacobian_and_rhs, the lanes',
   repeat times over the groups each */
HS_EXPORT void bench(int variant, long g, const double *s, const double *r, long repeat, double *ds_s,
                     double *jac_s, double *ds_v, double *jac_v, double *seconds)
{
    const hs_plant_equations *eq = &hs_plant_variants[variant];
    const hs_plant_lanes_equations *lanes = &hs_plant_lanes_variants[variant];
    double *k = malloc(sizeof(double) * 4 * g * NK), *ds_j = malloc(sizeof(double) * 4 * g * NS);
    hs_v *vs, *vr, *vk, *vds, *vjac;
    if (posix_memalign((void **)&vs, 32, sizeof(hs_v) * g * NS) || posix_memalign((void **)&vr, 32, sizeof(hs_v) * g * NR) ||
        posix_memalign((void **)&vk, 32, sizeof(hs_v) * g * NK) || posix_memalign((void **)&vds, 32, sizeof(hs_v) * g * NS) ||
        posix_memalign((void **)&vjac, 32, sizeof(hs_v) * g * NS * NS))
        abort();
    for (long l = 0; l < 4 * g; l++) eq->constants(r + NR * l, k + NK * l);
    for (long q = 0; q < g; q++)
        for (int l = 0; l < 4; l++) {
            for (int i = 0; i < NS; i++) vs[q * NS + i][l] = s[NS * (4 * q + l) + i];
            for (int i = 0; i < NR; i++) vr[q * NR + i][l] = r[NR * (4 * q + l) + i];
            for (int i = 0; i < NK; i++) vk[q * NK + i][l] = k[NK * (4 * q + l) + i];
        }
    double t[5];
    t[0] = now();
    for (long n = 0; n < repeat; n++)
        for (long l = 0; l < 4 * g; l++) {
            eq->rhs(s + NS * l, r + NR * l, k + NK * l, ds_s + NS * l);
            __asm__ volatile("" ::: "memory");
        }
    t[1] = now();
    for (long n = 0; n < repeat; n++)
        for (long q = 0; q < g; q++) {
            lanes->rhs(vs + q * NS, vr + q * NR, vk + q * NK, vds + q * NS);
            __asm__ volatile("" ::: "memory");
        }
    t[2] = now();
    for (int q = 0; q < g; q++)
        for (int l = 0; l < 4; l++)
            for (int i = 0; i < NS; i++) ds_v[NS * (4 * q + l) + i] = vds[q * NS + i][l];
    for (long n = 0; n < repeat; n++)
        for (long l = 0; l < 4 * g; l++) {
            eq->jacobian_and_rhs(s + NS * l, r + NR * l, k + NK * l, jac_s + NS * NS * l, ds_j + NS * l);
            __asm__ volatile("" ::: "memory");
        }
    t[3] = now();
    for (long n = 0; n < repeat; n++)
        for (long q = 0; q < g; q++) {
            lanes->jacobian_and_rhs(vs + q * NS, vr + q * NR, vk + q * NK, vjac + q * NS * NS, vds + q * NS);
            __asm__ volatile("" ::: "memory");
        }
    t[4] = now();
    for (int i = 0; i < 4; i++) seconds[i] = t[i + 1] - t[i];
    for (int q = 0; q < g; q++)
        for (int l = 0; l < 4; l++)
            for (int i = 0; i < NS * NS; i++) jac_v[NS * NS * (4 * q + l) + i] = vjac[(q * NS * NS) + i][l];
    free(k), free(ds_j), free(vs), free(vr), free(vk), free(vds), free(vjac);
}
"""


def build(folder: Path) -> ctypes.CDLL:
    """The Plant's generated equations, scalar and in lanes, as the core library compiles them (its flags,
    HS_LIBRARY), with the harness beside them in one unit."""
    plant, include = ROOT / "fmus" / "plant", ROOT / "hydroservo" / "csrc" / "include"
    source = folder / "vectorise.c"
    source.write_text('#define _POSIX_C_SOURCE 200112L\n#include "plant_equations.c"\n#include "plant_lanes.c"\n' + HARNESS)
    subprocess.run(["cc", *sources.FLAGS, *sources.LIBRARY, "-fPIC", "-shared", "-I", str(plant), "-I", str(include),
                    str(source), "-o", str(folder / "vectorise.so"), "-lm"], check=True, capture_output=True)
    return ctypes.CDLL(str(folder / "vectorise.so"))


def plants_at_states(groups: int) -> tuple[np.ndarray, np.ndarray]:
    """4 x groups plants of the default robustness spec (realistic), each at a state of a BS2 sine loop."""
    from hydrostudies import robustness as R
    from hydrostudies.scenarios import Scenario
    spec = R.Spec.read(None)
    factors = R.draw(spec, LANES * groups, 0, "lhs")
    loop = Scenario("bs2", "sine", engine="core").run(record=["y", "v", "p_A", "p_B", "x_v", "v_v", "F_fric"])
    rng = np.random.default_rng(0)
    info = binding.core.library().model("Plant")
    sigma_0 = info.by_name["sigma_0"].start
    s, r = [], []
    for i, t in enumerate(rng.choice(np.arange(1, len(loop.time)), LANES * groups, replace=False)):
        plant = R.sample_parameters(spec, factors[i], i, "sine", R.T_END)["Plant"]
        values = binding.real_values(plant)
        values[info.by_name["i_v"].index] = rng.uniform(-0.01, 0.01)
        r.append(values)
        # the bristles' deflection from the friction force it carries (sigma_0 z ~ F_fric)
        z = loop["F_fric"][t] / plant.get("sigma_0", sigma_0)
        s.append([loop["y"][t], loop["v"][t], loop["p_A"][t], loop["p_B"][t], loop["x_v"][t], loop["v_v"][t], z])
    return np.ascontiguousarray(s), np.ascontiguousarray(r)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--groups", type=int, default=50, help="groups of 4 plants")
    parser.add_argument("--repeat", type=int, default=4000, help="calls of each function per plant and round")
    parser.add_argument("--variant", default=variant_name(REALISTIC["friction"], REALISTIC["hydraulics"],
                                                          REALISTIC["valve"]),
                        help="the plant variant (default: the realistic plant's)")
    args = parser.parse_args(argv)
    names = [variant_name(*v) for v in VARIANTS]
    if args.variant not in names:
        raise SystemExit(f"--variant {args.variant!r} is not one of {', '.join(names)}")
    index = variant_index(*VARIANTS[names.index(args.variant)])
    s, r = plants_at_states(args.groups)
    n, ns = len(s), s.shape[1]
    with tempfile.TemporaryDirectory() as folder:
        lib = build(Path(folder))
        out = [np.zeros(n * m) for m in (ns, ns * ns, ns, ns * ns)]
        best = np.full(4, np.inf)
        seconds = np.zeros(4)
        d = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
        for _ in range(5):
            lib.bench(ctypes.c_int(index), ctypes.c_long(args.groups), d(s), d(r), ctypes.c_long(args.repeat),
                      *map(d, out), d(seconds))
            best = np.minimum(best, seconds)
    same = lambda a, b: np.array_equal(a.view(np.int64), b.view(np.int64))  # noqa: E731
    core_rhs = np.concatenate([binding.rhs(index, s[i], r[i]) for i in range(n)])
    core_jac = np.concatenate([_core_jacobian(index, s[i], r[i]) for i in range(n)])
    print(f"{n} plants of the default spec ({args.variant}), each at a state of a BS2 sine loop; the core's "
          f"plant_equations.c and plant_lanes.c ({LANES} lanes, AVX2), best of 5 rounds of {args.repeat} calls a plant:")
    print(f"  bits: scalar = the core's rhs {same(core_rhs, out[0])}, jacobian {same(core_jac, out[1])}; "
          f"4 lanes = scalar: rhs {same(out[2], out[0])}, jacobian {same(out[3], out[1])}")
    per = 1e9 * best / (args.repeat * n)
    print(f"  rhs               {per[0]:6.1f} ns a plant scalar, {per[1]:6.1f} ns in 4 lanes: {per[0] / per[1]:.2f} x")
    print(f"  jacobian_and_rhs  {per[2]:6.1f} ns a plant scalar, {per[3]:6.1f} ns in 4 lanes: {per[2] / per[3]:.2f} x")
    scalar_step = RHS_PER_STEP * per[0] + JACOBIANS_PER_STEP * per[2]
    vector_step = RHS_PER_STEP * per[1] + JACOBIANS_PER_STEP * per[3]
    loop = _loop_per_step()
    print(f"  the equations a 1 ms step ({RHS_PER_STEP} rhs, {JACOBIANS_PER_STEP} Jacobians): {scalar_step:.0f} ns "
          f"scalar, {vector_step:.0f} ns in 4 lanes ({scalar_step / vector_step:.2f} x)")
    print(f"  the single-run loop (realistic plant, every controller, both references): {loop:.0f} ns a step; "
          f"with the equations in 4 lanes and all else as it is: {loop - scalar_step + vector_step:.0f} ns "
          f"({(loop - scalar_step + vector_step) / loop:.2f} x; issue 38's target for a study's run: 0.5 x)")


def _core_jacobian(variant: int, s: np.ndarray, r: np.ndarray) -> np.ndarray:
    out = np.zeros(len(s) * len(s))
    binding.functions()["jacobian"](variant, binding.core.doubles(np.ascontiguousarray(s)),
                                    binding.core.doubles(np.ascontiguousarray(r)), binding.core.doubles(out))
    return out


def _loop_per_step() -> float:
    """ns of CPU a 1 ms step of the single-run loop, in this process (benchmarks/throughput.py's loop)."""
    from benchmarks.throughput import loop_cpu
    from hydrostudies.scenarios import T_END, STEP_SIZE
    return 1e9 * loop_cpu() / round(T_END / STEP_SIZE)


if __name__ == "__main__":
    main()
