#!/usr/bin/env bash
# The project's test command (named in README.md, run by .ci/run):
# every test on the CPU backend, then the Taichi kernel and physics tests
# again on Vulkan (Mesa's software driver in CI: the GPU code path).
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
  rc=0
  BREAKDEM_TEST_ARCH=vulkan python -m pytest -q -m taichi "$@" || rc=$?
  # exit 5 = no test collected (no kernel test selected by "$@"); anything else counts
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ]; then exit "$rc"; fi
else
  echo "Vulkan not available here: skipped the vulkan pass (CI installs mesa-vulkan-drivers)" >&2
  if [ "${CI:-}" = "true" ]; then exit 1; fi
fi
