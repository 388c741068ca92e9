#!/usr/bin/env bash
# Validates deploy/k8s/ with no cluster: YAML lint (yamllint), strict schema validation against
# several Kubernetes versions (kubernetes-validate ships the OpenAPI schemas, so it works offline),
# and the deployment's own properties (scripts/validate-k8s.py). Tools live in .venv-ci/k8s.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="${VENV_DIR:-$repo/.venv-ci/k8s}"
# The kubelet's preStop sleep action is served from 1.30 on (beta, on by default).
read -r -a versions <<<"${K8S_VERSIONS:-1.30.0 1.33.0 1.37.0}"

if [[ ! -x "$venv/bin/kubernetes-validate" || ! -x "$venv/bin/yamllint" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check \
        "kubernetes-validate==1.37.0" "yamllint==1.38.0" "PyYAML>=6"
fi

cd "$repo"
"$venv/bin/yamllint" --strict -d '{extends: default, rules: {line-length: {max: 100}}}' deploy/k8s/
echo "yamllint: ok"
manifests=(deploy/k8s/deployment.yaml deploy/k8s/service.yaml deploy/k8s/hpa.yaml deploy/k8s/pdb.yaml)
for v in "${versions[@]}"; do
    "$venv/bin/kubernetes-validate" --strict --quiet -k "$v" "${manifests[@]}"
    echo "kubernetes-validate $v: ok"
done
"$venv/bin/python" scripts/validate-k8s.py
