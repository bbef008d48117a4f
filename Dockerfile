# The service image: the gateway, the workers and beat all run from it (docker-compose.yml).

# The dashboard's 3D viewer (@google/model-viewer) and the API docs' scripts (swagger-ui-dist,
# redoc), each a self-contained file, pinned by package-lock.json.
FROM node:22-bookworm-slim AS viewer
WORKDIR /build
COPY package.json package-lock.json ./
RUN npm ci --omit=dev --no-audit --no-fund

FROM python:3.11-slim-bookworm

ENV PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /app

# The runtime dependencies alone first (pinned by constraints.txt), so that a code change
# reuses this layer. No torch, no Blender: those are the factory's.
COPY pyproject.toml constraints.txt ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" \
        > /tmp/requirements.txt \
    && pip install -c constraints.txt -r /tmp/requirements.txt

# The code and the shipped networks and templates (.dockerignore leaves the factory out).
# Editable, so that the code finds models/ next to itself (services.settings.ROOT = /app).
COPY api_schemas ./api_schemas
COPY services ./services
COPY workers ./workers
COPY models ./models
COPY --from=viewer /build/node_modules/@google/model-viewer/dist/model-viewer.min.js \
     ./node_modules/@google/model-viewer/dist/model-viewer.min.js
COPY --from=viewer /build/node_modules/swagger-ui-dist/swagger-ui-bundle.js \
     /build/node_modules/swagger-ui-dist/swagger-ui.css \
     /build/node_modules/swagger-ui-dist/favicon-32x32.png \
     ./node_modules/swagger-ui-dist/
COPY --from=viewer /build/node_modules/redoc/bundles/redoc.standalone.js ./node_modules/redoc/bundles/
RUN pip install --no-deps -e . \
    && useradd --system --uid 10001 --home-dir /app app \
    && mkdir -p /var/lib/garment-digitizer/artifacts /var/lib/garment-digitizer/beat \
    && chown -R app /var/lib/garment-digitizer

USER app
ENV GD_ENVIRONMENT=production GD_LOG_FORMAT=json GD_STORAGE_DIR=/var/lib/garment-digitizer/artifacts
EXPOSE 8000
CMD ["uvicorn", "--factory", "services.gateway.app:create_app", "--host", "0.0.0.0", "--port", "8000", \
     "--http", "services.gateway.protocol:ProblemHttpToolsProtocol"]
