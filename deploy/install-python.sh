#!/usr/bin/env bash
# Installs the Python client and what its tests need (zarr, moto, kubernetes-validate ...), only
# what is missing, into a virtual environment (default build/venv-python; GRIDLEAP_PYENV
# overrides). Prints nothing else.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv=${GRIDLEAP_PYENV:-$root/build/venv-python}
py=${PYTHON:-python3}
if [ ! -x "$venv/bin/python" ]; then
  echo "deploy/install-python.sh: creating $venv" >&2
  "$py" -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import numpy, pytest, websocket, PIL, gridleap, zarr, numcodecs, ome_zarr, jsonschema, openapi_spec_validator, ipywidgets" >/dev/null 2>&1; then
  echo "deploy/install-python.sh: pip install client/python[test]" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -e "$root/client/python[test]"
fi
# The store tests run an S3-compatible server (moto in server mode) from this venv.
if ! "$venv/bin/python" -c "import moto.server, boto3" >/dev/null 2>&1; then
  echo "deploy/install-python.sh: pip install moto[server]" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "moto[server]" boto3
fi
# The deploy tests check deploy/k8s against the Kubernetes schemas this package carries.
if ! "$venv/bin/python" -c "import kubernetes_validate" >/dev/null 2>&1; then
  echo "deploy/install-python.sh: pip install kubernetes-validate" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check kubernetes-validate
fi
