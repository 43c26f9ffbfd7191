#!/usr/bin/env bash
# Python packages for bench/plot.py and bench/peers/: installs vtk, matplotlib and numpy with pip,
# each only when it is missing (the Debian image ships none of them; VTK comes from its PyPI wheel).
set -euo pipefail
PY=${PYTHON:-python3}
missing=()
for mod in numpy matplotlib vtk; do
  if ! "$PY" -c "import $mod" >/dev/null 2>&1; then missing+=("$mod"); fi
done
if ((${#missing[@]})); then
  echo "install-bench: pip install ${missing[*]}"
  "$PY" -m pip install --quiet "${missing[@]}"
else
  echo "install-bench: numpy, matplotlib and vtk already present"
fi
"$PY" - <<'PYEOF'
import vtk, matplotlib, numpy
print("vtk", vtk.vtkVersion.GetVTKVersion(), "matplotlib", matplotlib.__version__, "numpy", numpy.__version__)
PYEOF
