#!/usr/bin/env bash
# The project's test command (named in README.md, run by .ci/run):
# every test on the CPU backend, then the Taichi kernel and physics tests
# (marker `taichi`) again on Vulkan (Mesa's software driver in CI: the GPU
# code path).  The Vulkan pass runs one pytest process per test: Taichi 1.7.4
# on lavapipe aborts once one process has allocated many field trees (each
# Simulation holds some), while every test alone passes.
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pytest -q "$@"
if python - <<'PY'
import sys
try:
    import taichi as ti
    ti.init(arch=ti.vulkan, log_level=ti.ERROR)
    ok = str(ti.lang.impl.current_cfg().arch).endswith("vulkan")
except Exception:
    ok = False
sys.exit(0 if ok else 1)
PY
then
  failed=()
  mapfile -t nodes < <(BREAKDEM_TEST_ARCH=vulkan python -m pytest --collect-only -q -m taichi "$@" 2>/dev/null | grep "::")
  if [ ${#nodes[@]} -eq 0 ]; then echo "vulkan pass: no taichi test selected"; fi
  for node in "${nodes[@]}"; do
    rc=0
    BREAKDEM_TEST_ARCH=vulkan python -m pytest -q -p no:cacheprovider "$node" || rc=$?
    if [ "$rc" -ne 0 ]; then failed+=("$node (exit $rc)"); fi
  done
  if [ ${#failed[@]} -gt 0 ]; then
    echo "vulkan pass failed in: ${failed[*]}" >&2
    exit 1
  fi
  echo "vulkan pass: every taichi test passed"
else
  echo "Vulkan not available here: skipped the vulkan pass (CI installs mesa-vulkan-drivers)" >&2
  if [ "${CI:-}" = "true" ]; then exit 1; fi
fi
