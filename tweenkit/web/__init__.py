"""The web side: the HTTP API and the generator's sessions (server, sessions) and the viewer's pages, beside their static files."""

MAX_UPLOAD_MB = 64  # the largest upload `tweenkit serve` takes unless --max-upload-mb says otherwise
