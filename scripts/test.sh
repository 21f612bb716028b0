#!/usr/bin/env bash
# The project's test command (named in README.md, run by .ci/run):
# every test on the CPU backend, then the Taichi kernel and physics tests
# (marker `taichi`) again on Vulkan (Mesa's software driver in CI: the GPU
# code path).  Each pass runs its tests in one pytest process per core
# (pytest-xdist; BREAKDEM_TEST_WORKERS to change: a number, or 0 for one
# process).
set -euo pipefail
cd "$(dirname "$0")/.."
workers="${BREAKDEM_TEST_WORKERS:-auto}"
python -m pytest -q -n "$workers" "$@"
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
  rc=0
  BREAKDEM_TEST_ARCH=vulkan python -m pytest -q -n "$workers" -m taichi -p no:cacheprovider "$@" || rc=$?
  if [ "$rc" -eq 5 ]; then echo "vulkan pass: no taichi test selected"; rc=0; fi
  if [ "$rc" -ne 0 ]; then echo "vulkan pass failed (exit $rc)" >&2; exit "$rc"; fi
  echo "vulkan pass: every taichi test passed"
else
  echo "Vulkan not available here: skipped the vulkan pass (CI installs mesa-vulkan-drivers)" >&2
  if [ "${CI:-}" = "true" ]; then exit 1; fi
fi
