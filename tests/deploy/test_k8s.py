"""deploy/k8s against the Kubernetes schemas (kubernetes-validate, strict: unknown fields are
errors), and the serve Deployment against gridleap itself: its catalog ConfigMap passes
proto/schemas/catalog.schema.json and starts a real `gridleap serve`, whose probe paths answer,
and the Secret it names supplies every credential (none is written in the file)."""
import json
import os
import pathlib
import subprocess
import urllib.request

import jsonschema
import kubernetes_validate
import pytest
import referencing
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[2]
K8S = ROOT / "deploy" / "k8s"
VERSION = kubernetes_validate.latest_version()


def documents(path):
    return [d for d in yaml.safe_load_all(path.read_text()) if d]


def serve_parts():
    docs = {d["kind"]: d for d in documents(K8S / "gridleap-serve.yaml")}
    assert set(docs) == {"ConfigMap", "Deployment", "Service"}
    return docs


@pytest.mark.parametrize("name", sorted(p.name for p in K8S.glob("*.yaml")))
def test_every_manifest_passes_the_kubernetes_schemas(name):
    docs = documents(K8S / name)
    assert docs
    for d in docs:
        kubernetes_validate.validate(d, VERSION, strict=True)


def test_the_gpu_request_is_a_valid_resource_once_uncommented():
    text = (K8S / "gridleap-serve.yaml").read_text()
    line = "# nvidia.com/gpu: 1"
    assert line in text
    docs = [d for d in yaml.safe_load_all(text.replace(line, line[2:])) if d]
    dep = next(d for d in docs if d["kind"] == "Deployment")
    assert dep["spec"]["template"]["spec"]["containers"][0]["resources"]["limits"]["nvidia.com/gpu"] == 1
    kubernetes_validate.validate(dep, VERSION, strict=True)


def test_credentials_come_from_the_secret_and_the_service_reaches_the_pods():
    p = serve_parts()
    pod = p["Deployment"]["spec"]["template"]
    env = {e["name"]: e for e in pod["spec"]["containers"][0]["env"]}
    for name in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "GRIDLEAP_TOKEN"):
        assert env[name]["valueFrom"]["secretKeyRef"] == {"name": "gridleap-s3", "key": name}
        assert "value" not in env[name]
    assert p["Service"]["spec"]["selector"].items() <= pod["metadata"]["labels"].items()
    ports = {q["name"] for q in pod["spec"]["containers"][0]["ports"]}
    assert p["Service"]["spec"]["ports"][0]["targetPort"] in ports


def catalog_schema():
    schemas = ROOT / "proto" / "schemas"
    registry = referencing.Registry().with_resources(
        (f.name, referencing.Resource.from_contents(json.loads(f.read_text()))) for f in schemas.glob("*.json"))
    return jsonschema.Draft7Validator(json.loads((schemas / "catalog.schema.json").read_text()), registry=registry)


def test_the_catalog_configmap_starts_gridleap_serve_and_the_probes_answer(tmp_path):
    p = serve_parts()
    catalog = json.loads(p["ConfigMap"]["data"]["catalog.json"])
    catalog_schema().validate(catalog)
    path = tmp_path / "catalog.json"
    path.write_text(json.dumps(catalog))
    container = p["Deployment"]["spec"]["template"]["spec"]["containers"][0]
    args = list(container["args"])
    assert args[args.index("--catalog") + 1] == "/etc/gridleap/catalog.json"
    args[args.index("--catalog") + 1] = str(path)
    args[args.index("--listen") + 1] = "127.0.0.1:0"  # the pod's 0.0.0.0 needs the Secret's token
    for flag, small in (("--pool-mb", "64"), ("--cache-mb", "64")):  # a test machine's sizes
        args[args.index(flag) + 1] = small
    binary = os.environ.get("GRIDLEAP_BIN") or str(ROOT / "build" / "release" / "server" / "cli" / "gridleap")
    # No S3 here: the sources fail fast (a closed port, one attempt) and are listed with errors.
    env = dict(os.environ, ASAN_OPTIONS=os.environ.get("ASAN_OPTIONS", "detect_leaks=0"),
               AWS_ENDPOINT_URL="http://127.0.0.1:9", GRIDLEAP_HTTP_ATTEMPTS="1")
    proc = subprocess.Popen([binary, *args, "--engine", "reference"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert "listening on" in line, line + proc.stderr.read()
        url = line.split("listening on ")[1].split()[0].rstrip("/")
        for probe in ("readinessProbe", "livenessProbe"):
            target = container[probe]["httpGet"]["path"]
            with urllib.request.urlopen(url + target, timeout=10) as r:
                assert r.status == 200, probe
        # Clients see the ids, not the bucket.
        with urllib.request.urlopen(url + "/api/v1/datasets", timeout=30) as r:
            listed = json.loads(r.read())
        assert sorted(d["id"] for d in listed) == sorted(catalog["datasets"])
        assert "s3://" not in json.dumps(listed) and "imaging" not in json.dumps(listed)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
