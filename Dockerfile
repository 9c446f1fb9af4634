# smart-trampoline: `trampoline serve` in a container, for a 64-bit Raspberry Pi OS (linux/arm64)
# and for x86-64 (linux/amd64) from one file:
#   docker buildx build --platform linux/arm64,linux/amd64 -t smart-trampoline .
# Every compiled dependency (numpy, opencv-python-headless, eclipse-zenoh, pydantic-core, uvloop,
# httptools) ships cp311 wheels for both, so nothing is compiled here. Run (USB/V4L2 camera):
#   docker run -d --name trampoline --network host --device /dev/video0 --group-add video \
#     -v trampoline-data:/data smart-trampoline --source /dev/video0 --zenoh-connect tcp/ROUTER:7447
# --network host lets the gym's Zenoh router and LAN clients reach the container.
# The Pi's CSI camera module needs libcamera/picamera2, which are not on PyPI: see
# docs/deployment.md, "Camera access in Docker" (or run natively with the systemd unit).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# The server finds config/ and web/ next to its package: install the tree in place (editable).
WORKDIR /opt/smart-trampoline
COPY pyproject.toml README.md ./
COPY estimator estimator
COPY simulator simulator
COPY analytics analytics
COPY server server
COPY trampoline trampoline
RUN pip install -e . \
 && useradd --system --create-home --home-dir /home/trampoline --groups video trampoline \
 && mkdir /data && chown trampoline /data
COPY config config
COPY web web
COPY scripts scripts
COPY deploy deploy

USER trampoline
VOLUME /data
# 8000: dashboard, REST, WebSocket. 7447: Zenoh, when given --zenoh-listen tcp/0.0.0.0:7447.
EXPOSE 8000 7447
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s \
  CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)"
# Reachable from the LAN: state-changing endpoints then need the token printed at first start.
# Arguments given to `docker run IMAGE ...` are added after these (e.g. --source /dev/video0).
ENTRYPOINT ["trampoline", "serve", "--host", "0.0.0.0", "--data-dir", "/data"]
