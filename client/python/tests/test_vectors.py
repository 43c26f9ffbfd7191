"""The proto/ frame test vectors decoded by the Python client."""
import json
import pathlib

import pytest

from gridleap import FrameError, decode_frame

VECTORS = pathlib.Path(__file__).resolve().parents[3] / "proto" / "vectors"
NAMES = sorted(p.stem for p in VECTORS.glob("*.bin"))


def test_there_are_vectors():
    assert len(NAMES) >= 12


@pytest.mark.parametrize("name", NAMES)
def test_vector(name):
    data = (VECTORS / f"{name}.bin").read_bytes()
    want = json.loads((VECTORS / f"{name}.json").read_text())
    if "error" in want:
        with pytest.raises(FrameError) as e:
            decode_frame(data)
        assert e.value.field == want["error"]
        return
    head, payload = decode_frame(data)
    for k, v in want["header"].items():
        got = getattr(head, "pass_" if k == "pass" else k)
        assert got == v, k
    assert payload.hex() == want["payload_hex"]
