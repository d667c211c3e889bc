#!/usr/bin/env bash
# Builds the benchmarks twice -- the README's configuration (no -march flags: what a user and an
# engine ship) and -march=native -- runs both alternating, and prints the medians and the ratios the
# issue-14 goals are stated in (README build / native build, run-time shaped / compiled shape,
# envmotion / Eigen, the step against the read-bandwidth roofline).
#   tools/bench_portable.sh [rounds]          (default 3 rounds of each build, 3 repetitions each)
# Environment: CXX (g++-12), ENVMOTION_BENCH_DIR (build-bench), ENVMOTION_BENCH_FILTER (regex),
#              ENVMOTION_BENCH_SKIP_BUILD=1 to rerun without building, ENVMOTION_BENCH_SKIP_RUN=1 to
#              print the tables of the last run again, ENVMOTION_BENCH_TIME=cpu|real (cpu: the
#              default, since a shared machine inflates wall time; the counters are per CPU second).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-3}"
cxx="${CXX:-g++-12}"
top="${ENVMOTION_BENCH_DIR:-build-bench}"
filter="${ENVMOTION_BENCH_FILTER:-^(driver_step|driver_network_only_baseline|paper_(fp32|bf16|int8)_(simd|dispatch)|paper_fp32_eigen_baseline|dynamic_default_simd|compiled_default_simd|fma_peak|read_bandwidth/18)$}"
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
common=(-DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_COMPILER=$cxx" -DENVMOTION_BUILD_TESTS=OFF -DENVMOTION_BUILD_EXAMPLES=OFF
        -DENVMOTION_BUILD_C_API=OFF -DENVMOTION_BUILD_BENCHMARKS=ON -DENVMOTION_INSTALL=OFF -DENVMOTION_UNITY=ON)
if [ "${ENVMOTION_BENCH_SKIP_BUILD:-0}" != 1 ]; then
  cmake "${generator[@]}" -S . -B "$top/readme" "${common[@]}" >/dev/null
  cmake "${generator[@]}" -S . -B "$top/native" "${common[@]}" -DCMAKE_CXX_FLAGS=-march=native >/dev/null
  for b in readme native; do
    echo "=== building $top/$b"
    cmake --build "$top/$b" --target envmotion_benchmarks -j"${ENVMOTION_JOBS:-$(nproc)}"
  done
fi
out="$top/results"
mkdir -p "$out"
[ "${ENVMOTION_BENCH_SKIP_RUN:-0}" = 1 ] || rm -f "$out"/*.json
for r in $(seq 1 "$rounds"); do
  [ "${ENVMOTION_BENCH_SKIP_RUN:-0}" = 1 ] && break
  for b in readme native; do
    echo "=== round $r: $b"
    "$top/$b/bin/envmotion_benchmarks" --benchmark_filter="$filter" --benchmark_repetitions=3 \
      --benchmark_report_aggregates_only=true --benchmark_format=json >"$out/$b.$r.json" 2>/dev/null
  done
done
python3 - "$out" "$rounds" "${ENVMOTION_BENCH_TIME:-cpu}" <<'PY'
import json, statistics, sys, os, re
out, rounds, which = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def load(build):
    times, counters = {}, {}
    for r in range(1, rounds + 1):
        d = json.load(open(os.path.join(out, f"{build}.{r}.json")))
        for b in d["benchmarks"]:
            if b.get("aggregate_name") != "median": continue
            name = b["run_name"]
            scale = {"ns": 1e-3, "us": 1.0, "ms": 1e3}[b["time_unit"]]
            times.setdefault(name, []).append(b[which + "_time"] * scale)
            for c in ("GFLOP/s", "GB/s", "weight_GB/s"):
                if c in b: counters.setdefault((name, c), []).append(b[c])
    ctx = d["context"]
    return {k: statistics.median(v) for k, v in times.items()}, {k: statistics.median(v) for k, v in counters.items()}, ctx
rt, rc, ctx = load("readme")
nt, nc, _ = load("native")
cpu = open("/proc/cpuinfo").read()
model = re.search(r"model name\s*:\s*(.*)", cpu).group(1)
print(f"\nCPU: {model}, {ctx.get('num_cpus')} cores at {ctx.get('mhz_per_cpu')} MHz, load average {os.getloadavg()[0]:.1f}; "
      f"{which} time, medians of {rounds} alternating rounds x 3 repetitions (us)")
print(f"{'benchmark':32} {'README build':>13} {'-march=native':>14} {'README/native':>14}")
for name in sorted(set(rt) | set(nt)):
    a, b = rt.get(name), nt.get(name)
    ratio = f"{a / b:.2f}x" if a and b else ""
    print(f"{name:32} {a if a else float('nan'):13.2f} {b if b else float('nan'):14.2f} {ratio:>14}")
def ratio(label, a, b, goal):
    if a and b: print(f"  {label:70} {a / b:6.2f}  (goal {goal})")
print("\nGoals (ratios of medians; lower is better unless stated):")
ratio("driver_step: README / native", rt.get("driver_step"), nt.get("driver_step"), "<= 1.1")
for w in ("fp32", "bf16", "int8"):
    ratio(f"paper {w}: README paper_{w}_dispatch / native paper_{w}_simd", rt.get(f"paper_{w}_dispatch"), nt.get(f"paper_{w}_simd"), "<= 1.1")
ratio("run-time shaped / compiled, default model (native build)", nt.get("dynamic_default_simd"), nt.get("compiled_default_simd"), "<= 1.1")
ratio("run-time shaped / compiled, paper fp32 (native build)", nt.get("paper_fp32_dispatch"), nt.get("paper_fp32_simd"), "<= 1.1")
ratio("paper_fp32_simd / paper_fp32_eigen_baseline (native build)", nt.get("paper_fp32_simd"), nt.get("paper_fp32_eigen_baseline"), "<= 1.0")
ratio("paper_fp32_dispatch / paper_fp32_eigen_baseline (README build)", rt.get("paper_fp32_dispatch"), rt.get("paper_fp32_eigen_baseline"), "<= 1.0")
bw = nc.get(("read_bandwidth/18", "GB/s"))
wgb = nc.get(("paper_fp32_simd", "weight_GB/s"))
if bw and wgb:
    print(f"  roofline: read_bandwidth/18 {bw:.1f} GB/s; paper_fp32_simd streams its weights at {wgb:.1f} GB/s = {100 * wgb / bw:.0f} % of it (goal >= 90 %)")
wgd = rc.get(("paper_fp32_dispatch", "weight_GB/s"))
bwr = rc.get(("read_bandwidth/18", "GB/s"))
if bwr and wgd:
    print(f"  roofline (README build): {bwr:.1f} GB/s; paper_fp32_dispatch at {wgd:.1f} GB/s = {100 * wgd / bwr:.0f} %")
pk = nc.get(("fma_peak", "GFLOP/s"))
if pk: print(f"  fma_peak {pk:.1f} GFLOP/s per core at the dispatched level")
PY
