"""Schema-driven fuzzing (schemathesis) of the whole API, on a bounded budget.

Every operation of the OpenAPI schema gets ``MAX_EXAMPLES`` generated requests. The
checks: no 5xx ever (``not_a_server_error``, every operation), and no schema-valid
request refused (``positive_data_acceptance``: a request the schema allows must not get
a 400/422), on every operation but those in :data:`BEYOND_THE_SCHEMA`, whose validity
depends on what JSON Schema cannot state; there a 422 names the field.
"""

import tempfile

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.specs.openapi.checks import positive_data_acceptance

from server.app import create_app
from server.config import StudioConfig
from server.security import CLIENT_HEADER

MAX_EXAMPLES = 8
DATA_DIR = tempfile.mkdtemp(prefix="wbc-fuzz-")
APP = create_app(
    StudioConfig(
        data_dir=DATA_DIR,
        viser=False,
        rerun=False,
        seed_examples=True,
        max_upload_bytes=2**20,
        # the schema states every job kind: accepted jobs queue, but none runs here
        max_jobs=0,
    )
)
PAGE = {"Host": "127.0.0.1", CLIENT_HEADER: "1"}  # the page on a loopback bind
#: operation -> why a schema-valid request may still be refused (422 naming the field)
BEYOND_THE_SCHEMA = {
    "POST /api/sessions": (
        "task_frames must be frames of the chosen robot; a context variable's high must "
        "exceed its low and its default lie in its range; names must be distinct"
    ),
    "POST /api/sessions/import": "the file must be a session archive",
    "PUT /api/controller/scene": "the scene and solver must fit each other and the robot",
    "PUT /api/controller/targets/{frame}": "wxyz must have unit norm",
    "PUT /api/controller/spec": "the spec must be a valid controller spec for the robot",
    "POST /api/robots": "the file must be a robot package (a zip of spec, URDF and meshes)",
}
schema = schemathesis.openapi.from_asgi("/openapi.json", APP, headers=PAGE)


@schema.parametrize()
@settings(
    max_examples=MAX_EXAMPLES,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=True,
)
def test_no_server_error_and_no_valid_request_refused(case):
    checks = [schemathesis.checks.not_a_server_error]
    if case.operation.label not in BEYOND_THE_SCHEMA:
        checks.append(positive_data_acceptance)
    response = case.call_and_validate(headers=PAGE, checks=checks)
    if response.status_code == 422:
        assert response.json()["field"] or response.json()["errors"], response.text
