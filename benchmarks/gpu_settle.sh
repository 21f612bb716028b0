#!/usr/bin/env bash
# The GPU run of the settle benchmark as one command, for a machine with an NVIDIA GPU (CUDA):
# the contact-mechanics tests on cuda, then the settle benchmark (SPEC: benchmarks/settle/SPEC.md)
# on cuda at N = 64 000 (early and dense) and early only at 512 000 and 4.10 M; about 9 minutes
# with the default time limits (one device call).
#
#   bash benchmarks/gpu_settle.sh                 # results in runs/gpu/
#   WHEELS=.whl RESULTS=$OUT bash benchmarks/gpu_settle.sh
#
# WHEELS: a folder of wheels to install first (a machine without network: taichi and dill
# at least, meshio for the mesh tests), into /tmp/breakdem-site, with the repository on PYTHONPATH.
# RESULTS: where the few summary files go (results_settle_gpu.json/.md, the logs); the per-run
# records stay under runs/gpu/settle.  SIZES, EARLY_ONLY: lattice edges (N = nside³) to override;
# ARCH: breakdem's backend (default cuda; cpu or vulkan to try the script without a GPU).
# Each part has a time limit (TEST_TIMEOUT, BENCH_TIMEOUT [s]); the benchmark writes its results
# after every run, so a cut-off run still reports what finished.
set -uo pipefail
cd "$(dirname "$0")/.."
work=runs/gpu
results=${RESULTS:-$work}
mkdir -p "$work" "$results"
if [ -n "${WHEELS:-}" ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/breakdem-site "$WHEELS"/*.whl || exit 1
  export PYTHONPATH=/tmp/breakdem-site:$PWD${PYTHONPATH:+:$PYTHONPATH}
fi
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>&1 | tee "$results/gpu.txt"

# 1. the physics on the backend: Hertz impacts (Chung & Ooi), restitution, energy, neighbour search,
#    pair blocks, capacity and stability (the same tests CI runs on cpu and vulkan)
#    (-v: a run cut off by its time limit still says which tests passed)
BREAKDEM_TEST_ARCH=${ARCH:-cuda} timeout "${TEST_TIMEOUT:-180}" python3 -m pytest -v -p no:cacheprovider -m taichi \
  tests/contact/test_chung_ooi.py tests/engine/test_pair_blocks.py tests/benchmarks/test_bench_settle.py tests/engine/test_dem_energy.py \
  tests/engine/test_dem_normal_impact.py tests/engine/test_engine_neighbors.py tests/engine/test_engine_capacity.py \
  tests/engine/test_engine_stability.py 2>&1 | tee "$results/tests_${ARCH:-cuda}.log"

# 2. the benchmark (compile time out of the timing, reported separately)
timeout "${BENCH_TIMEOUT:-360}" python3 benchmarks/bench_settle.py --arch "${ARCH:-cuda}" --codes breakdem \
  --sizes ${SIZES:-40} --phases early dense --repeats 1 --early-only-sizes ${EARLY_ONLY:-80 160} \
  --out "$work/settle" --results "$results/results_settle_gpu" 2>&1 | tee "$results/bench_${ARCH:-cuda}.log"
