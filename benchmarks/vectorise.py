"""Does vectorising the Plant across plants pay?  Its generated equations, 4 plants a call with AVX2 (not a test).

    python benchmarks/vectorise.py [--groups 50] [--repeat 4000] [--variant NAME]

Issue 38 asks for a batched core entry vectorised across plants where that measures faster.  The plant's
generated equations are most of the loop's arithmetic (the right-hand side 5.6 times and the Jacobian 1.1 times
a 1 ms step, docs/core.md), so they are where a structure-of-arrays integrator would gain or not.  This benchmark
measures that gain before anything is built on it:

* the generated ``rhs`` and ``jacobian_and_rhs`` of one variant (the realistic plant's by default) are taken
  from ``fmus/plant/plant_equations.c`` as they are and compiled twice in one C++ translation unit (g++, the
  core's flags, ``-mavx2``): once for ``double``, once for a vector of 4 doubles (GCC's vector extensions:
  ``+ - * /`` lane by lane, a relation a mask, ``?:`` a blend of both branches).  The non-smooth primitives of
  ``hs_plant.h`` get vector twins (masks and blends, the same operations lane by lane); exp and log, where a
  lane needs libm's, are libm's lane by lane, so that every lane's bits are the scalar's;
* 4 x ``--groups`` plants, drawn by the default robustness spec, each at a state of a BS2 sine loop;
* it checks the 4-lane results against the scalar ones, and the scalar copy against the core's own
  ``hs_plant_rhs``, bit for bit, and prints each function's time per plant both ways (best of 5 rounds);
* and what the loop would gain: the equations' time per step both ways (5.6 right-hand sides and 1.1
  Jacobians), beside the single-run loop's CPU per step (the realistic plant under each controller).

What it leaves out, and a batched integrator would have to do: the LU decomposition (partial pivoting per
lane: blends), the stage sums (4 lanes of plain arithmetic), per-plant step control (lanes that finish their
interval idle while another retries), the controller's law, the reference, and the exchange of signals.
"""
from __future__ import annotations

import argparse
import ctypes
import re
import subprocess
import sys
import tempfile
import time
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

VECTOR_PRIMITIVES = r"""
typedef double V __attribute__((vector_size(32)));
typedef long long M __attribute__((vector_size(32)));
static const V NEGATIVE_ZERO = {-0.0, -0.0, -0.0, -0.0};  /* the sign bit alone */
static inline V fabs(V x) { return (V)((M)x & ~(M)NEGATIVE_ZERO); }
static inline V sqrt(V x) { return __builtin_ia32_sqrtpd256(x); }
static inline V copysign(V a, V b) { const M sign = (M)NEGATIVE_ZERO; return (V)(((M)a & ~sign) | ((M)b & sign)); }
static long lane_by_lane;  /* the calls of libm's exp or log lane by lane, counted over the vector rhs's loop */
static inline int any(M m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }
/* hs_plant.h's primitives, each branch computed and the lane's taken: the scalar's operations lane by lane */
static inline V hs_ssqrt(V dp, V dp_lam) {
    const V s = dp / dp_lam;
    const V laminar = sqrt(dp_lam) * (5.0 * s - s * s * s) * 0.25;
    return ((dp_lam > 0.0) & (fabs(dp) < dp_lam)) ? laminar : copysign(sqrt(fabs(dp)), dp); }
static inline V hs_ssqrt_slope(V dp, V dp_lam) {
    const V s = dp / dp_lam;
    const V laminar = (5.0 - 3.0 * s * s) * 0.25 / sqrt(dp_lam);
    const V turbulent = (dp != 0.0) ? 0.5 / sqrt(fabs(dp)) : (V){} + HUGE_VAL;
    return ((dp_lam > 0.0) & (fabs(dp) < dp_lam)) ? laminar : turbulent; }
static inline V hs_clip(V x, V limit) { return x < -limit ? -limit : (x > limit ? limit : x); }
static inline V hs_clip_slope(V x, V limit) { return fabs(x) < limit ? 1.0 : 0.0; }
static inline V hs_sign(V x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }
/* the polynomial and the underflow in the vector; libm's exp lane by lane if any lane needs it */
static inline V hs_exp(V x) {
    const M small = fabs(x) <= 0x1p-5, under = x < -746.0;
    if (any(~(small | under))) { lane_by_lane++; V out; for (int i = 0; i < 4; i++) out[i] = hs_exp(x[i]); return out; }
    V q = (V){} + 1.0 / 40320.0;
    q = q * x + 1.0 / 5040.0; q = q * x + 1.0 / 720.0; q = q * x + 1.0 / 120.0; q = q * x + 1.0 / 24.0;
    q = q * x + 1.0 / 6.0; q = q * x + 0.5; q = q * x + 1.0;
    return small ? q * x + 1.0 : (V){}; }
/* zero where the air is all dissolved; its exp and log lane by lane where some is not */
static inline V hs_free_air_expansion(V p, V p_atm, V p_crit, V q, V m) {
    if (!any((p <= 0.0) | (p + p_atm < p_crit))) return (V){};
    lane_by_lane++; V out; for (int i = 0; i < 4; i++) out[i] = hs_free_air_expansion(p[i], p_atm[i], p_crit[i], q[i], m[i]); return out; }
"""

HARNESS = r"""
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
/* g groups of 4 plants: s (4g x NS), r (4g x NR), plant by plant; out: ds and jac both ways (4g x ...), plant by
   plant; seconds: the scalar rhs, the vector rhs, the scalar jacobian_and_rhs, the vector one, repeat times over
   the groups each */
extern "C" void bench(long g, const double *s, const double *r, long repeat, double *ds_s, double *jac_s,
                      double *ds_v, double *jac_v, double *seconds, long *fallbacks) {
    double (*k)[NK] = new double[4 * g][NK];
    V (*vs)[NS] = new V[g][NS], (*vr)[NR] = new V[g][NR], (*vk)[NK] = new V[g][NK];
    V (*vds)[NS] = new V[g][NS], (*vjac)[NS * NS] = new V[g][NS * NS];
    double *ds_j = new double[4 * g * NS];
    for (long l = 0; l < 4 * g; l++) constants_s(r + NR * l, k[l]);
    for (long q = 0; q < g; q++)
        for (int l = 0; l < 4; l++) {
            for (int i = 0; i < NS; i++) vs[q][i][l] = s[NS * (4 * q + l) + i];
            for (int i = 0; i < NR; i++) vr[q][i][l] = r[NR * (4 * q + l) + i];
            for (int i = 0; i < NK; i++) vk[q][i][l] = k[4 * q + l][i];
        }
    double t[5];
    t[0] = now();
    for (long n = 0; n < repeat; n++)
        for (long l = 0; l < 4 * g; l++) { rhs_s(s + NS * l, r + NR * l, k[l], ds_s + NS * l); asm volatile("" ::: "memory"); }
    t[1] = now();
    lane_by_lane = 0;
    for (long n = 0; n < repeat; n++)
        for (long q = 0; q < g; q++) { asm volatile("" : : "r"(vs), "r"(vds) : "memory"); rhs_v(vs[q], vr[q], vk[q], vds[q]); }
    t[2] = now();
    *fallbacks = lane_by_lane;
    for (long n = 0; n < repeat; n++)
        for (long l = 0; l < 4 * g; l++) {
            jacobian_and_rhs_s(s + NS * l, r + NR * l, k[l], jac_s + NS * NS * l, ds_j + NS * l);
            asm volatile("" ::: "memory");
        }
    t[3] = now();
    for (long n = 0; n < repeat; n++)
        for (long q = 0; q < g; q++) {
            asm volatile("" : : "r"(vs), "r"(vjac) : "memory");
            jacobian_and_rhs_v(vs[q], vr[q], vk[q], vjac[q], vds[q]);
        }
    t[4] = now();
    for (int i = 0; i < 4; i++) seconds[i] = t[i + 1] - t[i];
    for (int q = 0; q < g; q++)
        for (int l = 0; l < 4; l++) {
            for (int i = 0; i < NS * NS; i++) jac_v[NS * NS * (4 * q + l) + i] = vjac[q][i][l];
        }
    /* the vector rhs's results, computed once more (the jacobian's loop wrote vds) */
    for (long q = 0; q < g; q++) rhs_v(vs[q], vr[q], vk[q], vds[q]);
    for (int q = 0; q < g; q++)
        for (int l = 0; l < 4; l++)
            for (int i = 0; i < NS; i++) ds_v[NS * (4 * q + l) + i] = vds[q][i][l];
    delete[] k; delete[] vs; delete[] vr; delete[] vk; delete[] vds; delete[] vjac; delete[] ds_j;
}
"""


def translation_unit(variant: str) -> str:
    """The C++ source: the variant's generated functions as they are, for double and for 4 lanes."""
    plant = ROOT / "fmus" / "plant"
    text = (plant / "plant_equations.c").read_text()

    def function(kind: str) -> str:
        m = re.search(rf"^static void {kind}_{variant}\(.*?^}}\n", text, re.S | re.M)
        if m is None:
            raise SystemExit(f"no {kind}_{variant} in plant_equations.c")
        return m.group(0)
    header = (plant / "plant_equations.h").read_text()
    n_states = int(re.search(r"HS_N_STATES = (\d+)", header).group(1))
    n_constants = int(re.search(r"HS_PLANT_N_CONSTANTS = (\d+)", header).group(1))
    n_reals = int(re.search(r"HS_PLANT_N_REAL = (\d+)", (plant / "plant_vars.h").read_text()).group(1))
    defines = "\n".join(line for line in (plant / "plant_vars.h").read_text().splitlines()
                        if line.startswith("#define HS_PLANT_"))
    states = re.search(r"^enum \{ HS_S_Y.*$", header, re.M).group(0)
    scalar = "".join(function(k).replace(f"_{variant}(", "_s(") for k in ("constants", "rhs", "jacobian_and_rhs"))
    vector = "".join(function(k).replace(f"_{variant}(", "_v(") for k in ("rhs", "jacobian_and_rhs"))
    vector = vector.replace("const double *", "const V *").replace("double *", "V *")
    vector = vector.replace("const double t", "const auto t")  # a relation stays a mask, a value a vector
    vector = re.sub(r"(\w+\[\w+\]) = (-?[0-9.e+-]+);", r"\1 = (V){} + \2;", vector)  # a constant entry, broadcast
    return "\n".join([
        "#include <math.h>", "#include <time.h>", defines, states,
        f"enum {{ NS = {n_states}, NK = {n_constants}, NR = {n_reals} }};",
        (plant / "hs_plant.h").read_text(), VECTOR_PRIMITIVES, scalar, vector, HARNESS])


def build(variant: str, folder: Path) -> ctypes.CDLL:
    source = folder / "vectorise.cpp"
    source.write_text(translation_unit(variant))
    flags = [f for f in sources.FLAGS if f != "-std=c99" and "implicit-function" not in f]  # C's alone
    subprocess.run(["g++", *flags, "-mavx2", "-fPIC", "-shared", str(source), "-o", str(folder / "vectorise.so")],
                   check=True)
    lib = ctypes.CDLL(str(folder / "vectorise.so"))
    return lib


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
        lib = build(args.variant, Path(folder))
        out = [np.zeros(n * m) for m in (ns, ns * ns, ns, ns * ns)]
        best = np.full(4, np.inf)
        seconds, fallbacks = np.zeros(4), ctypes.c_long(0)
        d = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
        for _ in range(5):
            lib.bench(ctypes.c_long(args.groups), d(s), d(r), ctypes.c_long(args.repeat), *map(d, out), d(seconds),
                      ctypes.byref(fallbacks))
            best = np.minimum(best, seconds)
    same = lambda a, b: np.array_equal(a.view(np.int64), b.view(np.int64))  # noqa: E731
    core_rhs = np.concatenate([binding.rhs(index, s[i], r[i]) for i in range(n)])
    core_jac = np.concatenate([_core_jacobian(index, s[i], r[i]) for i in range(n)])
    print(f"{n} plants of the default spec ({args.variant}), each at a state of a BS2 sine loop; g++ -mavx2, "
          f"{LANES} lanes, best of 5 rounds of {args.repeat} calls a plant:")
    print(f"  bits: scalar copy = the core's rhs {same(core_rhs, out[0])}, jacobian {same(core_jac, out[1])}; "
          f"4 lanes = scalar: rhs {same(out[2], out[0])}, jacobian {same(out[3], out[1])}")
    per = 1e9 * best / (args.repeat * n)
    print(f"  rhs               {per[0]:6.1f} ns a plant scalar, {per[1]:6.1f} ns in 4 lanes: {per[0] / per[1]:.2f} x")
    print(f"                    (libm's exp or log lane by lane: {fallbacks.value / (args.repeat * args.groups):.2f} "
          f"times a 4-lane call; its exp's polynomial, its underflow and the dissolved air's zero in the vector)")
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
