from app.commands.server import render_openapi
from app.config import PROJECT_ROOT


def test_openapi_yaml_matches_the_app():
    on_disk = (PROJECT_ROOT / "openapi.yaml").read_text()
    assert on_disk == render_openapi(), "openapi.yaml is stale: run `exemplar openapi`"
