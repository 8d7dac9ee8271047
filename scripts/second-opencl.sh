#!/usr/bin/env bash
# A second CPU OpenCL beside PoCL, to run the tests on two implementations: Intel's
# runtime from PyPI (about 1 GB) installed into PREFIX (default ~/.local/intel-opencl),
# and an OpenCL vendors folder that lists it. PoCL needs no entry: pyopencl's own ICD
# loader finds it (listing it too would show it twice). Prints what to export.
#   bash scripts/second-opencl.sh [PREFIX]
set -euo pipefail
prefix="${1:-$HOME/.local/intel-opencl}"
python3 -m venv "$prefix"
"$prefix/bin/pip" install --quiet intel-opencl-rt intel-cmplr-lib-rt tbb
lib="$(find "$prefix/lib" -maxdepth 1 -name 'libintelocl.so*' ! -name '*gdb*' | head -n 1)"
if [ -z "$lib" ]; then
    echo "second-opencl: libintelocl.so was not installed under $prefix/lib" >&2
    exit 1
fi
mkdir -p "$prefix/vendors"
echo "$lib" > "$prefix/vendors/intel.icd"
echo "export OCL_ICD_VENDORS=$prefix/vendors LD_LIBRARY_PATH=$prefix/lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
