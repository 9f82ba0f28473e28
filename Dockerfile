# uav-sitl: the simulator and the autopilot in one image, serving ground stations on
# UDP 14550 (udpin) and TCP 5760. UAV_COUNT=N starts N vehicles (system ids 1..N, state in
# /data/vehicle-ID): vehicle i serves TCP 5760+10*i and UDP 14550+10*i, as SITL's instances.
FROM debian:bookworm-slim

RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 python3-venv \
 && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 1000 uav
WORKDIR /opt/uav-sitl
COPY pyproject.toml README.md ./
COPY sitl ./sitl
COPY autopilot ./autopilot
COPY gcs_tools ./gcs_tools
COPY harness ./harness
COPY analysis ./analysis
COPY uavmath ./uavmath
COPY uavlink ./uavlink
COPY missions ./missions
COPY docker ./docker
# The last step compiles the physics kernels (numba) into the image, so a container starts warm.
RUN python3 -m venv /opt/venv \
 && if [ -s docker/extra-ca.pem ]; then export PIP_CERT=/opt/uav-sitl/docker/extra-ca.pem; fi \
 && /opt/venv/bin/pip install --no-cache-dir . \
 && rm -f docker/extra-ca.pem \
 && /opt/venv/bin/python -c "from sitl.simulator import Simulator; s = Simulator(); s.start_in_trim(18.0); s.advance(0.1)" \
 && mkdir -p /data && chown uav /data

USER uav
ENV PATH=/opt/venv/bin:$PATH \
    UAV_SPEEDUP=1 \
    UAV_GCS="tcpin:0.0.0.0:5760 udpin:0.0.0.0:14550" \
    UAV_SIM_ARGS="" \
    UAV_COUNT=1 \
    UAV_HIL_PORT=9002
# Vehicle 0's ports; vehicle i's are 10*i above (publish e.g. -p 5760-5790:5760-5790 for four).
# The HIL links stay on loopback, on 9002+10*i (SITL's simulator ports): clear of 14550+10*i.
EXPOSE 14550/udp 5760/tcp
VOLUME /data

# The container opts in to all interfaces explicitly (UAV_GCS); native runs bind to loopback.
# Link order as natively: TCP 5760 is link 0 (SR0_ stream rates), UDP 14550 link 1 (SR1_).
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=3 \
  CMD python3 -c "import socket,sys; s=socket.create_connection(('127.0.0.1',5760),2); s.settimeout(3); sys.exit(0 if s.recv(1) else 1)"

STOPSIGNAL SIGTERM
ENTRYPOINT ["sh", "-c", "exec uav-gcs up --count \"$UAV_COUNT\" --hil-port \"$UAV_HIL_PORT\" --speedup \"$UAV_SPEEDUP\" --state-dir /data $(for u in $UAV_GCS; do printf -- '--gcs %s ' \"$u\"; done) -- $UAV_SIM_ARGS \"$@\"", "--"]
