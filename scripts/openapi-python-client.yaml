# openapi-python-client 0.29.1 settings for scripts/client-check.sh (and the README's example).
#
# The SVG of POST /v1/iso-error/svg is read as bytes (a File), as its schema says
# (`format: binary`); the generator knows only JSON, octet-stream and text answers.
content_type_overrides:
  image/svg+xml: application/octet-stream
# Works around a bug of the generator's templates (0.29.1, endpoint_macros.py.jinja): an operation
# with two request media types (JSON, and the multipart/form-data of NPY arrays) is written with
# `body: A | B | Unset = UNSET`, but `Unset` is not imported, so the module fails to import
# (`{% set body_required = ... %}` inside the loop never leaves it). The hook adds the import;
# nothing else is changed, and no formatter runs (ruff is not installed in the check's venv).
post_hooks:
  - "grep -rl --include='*.py' 'from ...types import Response, UNSET$' api | xargs -r sed -i 's/^from ...types import Response, UNSET$/from ...types import Response, UNSET, Unset/'"
