"""Schemathesis against the app's own OpenAPI schema: no generated request gets a 5xx.

Every operation gets generated requests that fit the schema and ones that do not, sent
in-process through schemathesis' ASGI client (which runs the app's lifespan); the
operations on one recording get a further pass aimed at a real stored recording.
"""

from __future__ import annotations

import contextlib
from collections import Counter

import schemathesis
from box_adapter import BoxAdapter
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis.generation.modes import GenerationMode
from server_testlib import make_recording

from server.app import create_app
from server.services import build_services
from server.settings import Settings

MAX_EXAMPLES = 12
REAL = {"task": "slide_cube", "rec_id": "demo-1"}


def test_no_generated_request_gets_a_server_error(tmp_path) -> None:
    data_dir = tmp_path / "data"
    make_recording(data_dir / "slide_cube" / "demo-1.mcap", stage="kinesthetic")
    cfg = Settings(
        data_dir=data_dir,
        token=None,
        max_workers=1,
        extra_hosts=("testserver",),  # the Host schemathesis' in-process client sends
        max_upload_bytes=1 << 20,
    )
    services = build_services(cfg, live_adapter=BoxAdapter)
    schema = schemathesis.openapi.from_asgi("/openapi.json", create_app(cfg, services=services))
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 20
    failures: list[tuple] = []
    statuses: Counter[int] = Counter()

    def run(strategy, operation) -> None:
        @given(case=strategy)
        @settings(
            max_examples=MAX_EXAMPLES,
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def check(case) -> None:
            response = case.call()
            statuses[response.status_code] += 1
            if response.status_code >= 500:
                failures.append((case.method, case.formatted_path, case.query, response.text[:300]))
            if (
                operation.path in ("/api/jobs", "/api/recordings/import")
                and case.method == "POST"
                and response.status_code == 202
            ):
                services.jobs.cancel(response.json()["id"])  # fuzzing must not start real work

        check()

    for operation in operations:
        run(operation.as_strategy(), operation)
        if any(len(part) for part in (operation.path_parameters, operation.query, operation.body)):
            # Unsatisfiable: unconstrained strings, nothing of it can be invalid.
            with contextlib.suppress(Unsatisfiable):
                run(operation.as_strategy(generation_mode=GenerationMode.NEGATIVE), operation)
    for operation in operations:
        if "{rec_id}" in operation.path and operation.method.upper() != "DELETE":
            run(operation.as_strategy(path_parameters=REAL), operation)
    assert failures == []
    assert statuses[200] > 0 and statuses[422] > 0 and statuses[404] > 0
