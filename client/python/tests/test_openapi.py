"""The protocol documents as a live server serves them pass validators that others wrote:
openapi-spec-validator on /openapi.json (its $refs resolve against the server, which serves
proto/ under /proto/), and every JSON Schema of proto/ against its own metaschema."""
import json
import pathlib
import urllib.request

import jsonschema
import pytest
from openapi_spec_validator import validate

ROOT = pathlib.Path(__file__).resolve().parents[3]

SCHEMAS = sorted((ROOT / "proto" / "schemas").glob("*.schema.json")) + [ROOT / "proto" / "batch-job.schema.json"]


def get_json(url):
    with urllib.request.urlopen(url, timeout=10) as r:
        assert r.status == 200
        return json.load(r)


def test_openapi_document_is_valid_with_its_references(server):
    url = server.url + "/openapi.json"
    spec = get_json(url)
    assert spec["openapi"].startswith("3.1")
    validate(spec, base_uri=url)  # raises OpenAPIValidationError naming the path


def test_openapi_validator_rejects_a_broken_reference(server):
    # Guards the test above: the validator does follow the references to the server.
    url = server.url + "/openapi.json"
    spec = get_json(url)
    spec["components"]["schemas"]["Dataset"] = {"$ref": "/proto/schemas/no-such.schema.json"}
    with pytest.raises(Exception):
        validate(spec, base_uri=url)


@pytest.mark.parametrize("path", SCHEMAS, ids=lambda p: p.name)
def test_schema_passes_its_metaschema(path):
    schema = json.loads(path.read_text())
    cls = jsonschema.validators.validator_for(schema, default=None)
    assert cls is not None, f"{path.name}: $schema names no metaschema jsonschema knows"
    cls.check_schema(schema)


def test_server_serves_the_schemas_of_the_tree(server):
    for path in SCHEMAS:
        if path.parent.name == "schemas":
            assert get_json(server.url + "/proto/schemas/" + path.name) == json.loads(path.read_text())
