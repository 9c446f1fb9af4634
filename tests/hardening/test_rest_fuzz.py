"""Property-based fuzzing of the REST API against its own OpenAPI schema (schemathesis): no 5xx,
every response as the schema says, nonsense refused (strict models: lax parsing is a finding).

Each operation gets ``EXAMPLES`` valid and as many invalid requests (schemathesis's positive and
negative generation), sent to a real uvicorn on 127.0.0.1 with a fresh data folder; every
response goes through schemathesis's full set of checks (``call_and_validate``).
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis.generation.modes import GenerationMode
from schemathesis.specs.openapi.checks import positive_data_acceptance

from server.app import create_app
from tests.hardening.conftest import ContactStreamSource, LiveServer, StreamEstimator, jump_frames, make_settings

EXAMPLES = 40


@schemathesis.serializer("application/toml")
def _toml(ctx, value):
    # The configuration routes take TOML text; schemathesis generates any string for them.
    return value.encode("utf-8", "surrogatepass") if isinstance(value, str) else str(value).encode()


@pytest.fixture(scope="module")
def fuzzed_server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    stream, frames, by_frame = jump_frames(3)
    app = create_app(make_settings(tmp), source_factory=lambda s: ContactStreamSource(frames, rate_hz=90),
                     estimator=StreamEstimator(by_frame), announce=lambda text: None)
    with LiveServer(app) as server:
        yield server


def _operations(server):
    schema = schemathesis.openapi.from_url(server.http + "/openapi.json")
    return [result.ok() for result in schema.get_all_operations()]


def _opaque_body(operation) -> bool:
    """A body the schema only calls "a string" (TOML) or "an object" (a calibration file): the
    schema cannot say which of those are valid, so refusing one it allows is right, and only
    schemathesis's "schema-valid request rejected" check is left out for those operations
    (their hostile-content refusals are tests/hardening/test_files.py)."""
    content = operation.definition.raw.get("requestBody", {}).get("content", {})
    return any(c.get("schema") in ({"type": "string"}, {"type": "object"}) for c in content.values())


def _fuzz(operation, mode: GenerationMode) -> None:
    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True,
              database=None)
    def run(case):
        case.call_and_validate(excluded_checks=[positive_data_acceptance] if _opaque_body(operation) else None)

    run()


@pytest.mark.slow
@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_rest_api_conforms_to_its_schema_and_never_fails(fuzzed_server, mode):
    operations = _operations(fuzzed_server)
    assert len(operations) >= 12  # the schema lists the whole API
    failures = {}
    for operation in operations:
        try:
            _fuzz(operation, mode)
        except Unsatisfiable:
            assert mode is GenerationMode.NEGATIVE  # an operation without inputs has no invalid ones
        except BaseException as exc:  # noqa: BLE001 (hypothesis raises groups); gather every operation's finding, then fail once with all
            failures[f"{operation.method.upper()} {operation.path}"] = str(exc)[:1500]
    assert not failures, "\n\n".join(f"{k}: {v}" for k, v in failures.items())
