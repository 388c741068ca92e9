# openapi-python-client 0.29.1 settings for scripts/client-check.sh (and the README's example).
# What they change in the generated code, and why:
#
# 1. The SVG of POST /v1/iso-error/svg is read as bytes (a File), as its schema says
#    (`format: binary`); the generator knows only JSON, octet-stream and text answers.
content_type_overrides:
  image/svg+xml: application/octet-stream
# 2. A bug of the generator's templates (0.29.1, endpoint_macros.py.jinja): an operation with
#    two request media types (JSON, and the multipart/form-data of NPY arrays: every POST /v1)
#    is written with `body: A | B | Unset = UNSET` (`{% set body_required = ... %}` inside the
#    loop never leaves it), but `Unset` is imported only when some parameter or body of the
#    operation is optional, and none is; the module then fails to import (NameError: name
#    'Unset' is not defined). The hook adds `Unset` to the `...types` import of every generated
#    module that uses it without importing it. It runs in the project directory, which is the
#    package itself under `--meta none` and holds it under poetry, setup, pdm and uv, so it
#    searches from `.`; a module that already imports `Unset` is left alone, so the hook does
#    nothing once the spec gives each such operation an optional parameter. Nothing else is
#    changed, and no formatter runs (ruff, the generator's default hook, is not installed).
post_hooks:
  - >-
    grep -rlZ --include='*.py' -e '| Unset = UNSET' . |
    xargs -0r grep -LZ -E '^from \.\.\.types import .*\bUnset\b' |
    xargs -0r sed -i 's/^from \.\.\.types import Response, UNSET$/from ...types import Response, UNSET, Unset/'
