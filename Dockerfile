# uav-sitl: the simulator and the autopilot in one image, serving ground stations on
# UDP 14550 (udpin) and TCP 5760. UAV_COUNT=N starts N vehicles (system ids 1..N, state in
# /data/vehicle-ID): vehicle i serves TCP 5760+10*i and UDP 14550+10*i, as SITL's instances.
#
# Three stages: the first installs the package and trims what the stack never loads (docker/slim.sh
# says what and why); the second is the bare interpreter and that environment, less what the base
# image carries for nothing; the image is the second's file system in one layer, so it holds only
# what runs the stack.
FROM debian:bookworm-slim AS build

RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 python3-venv binutils \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/uav-sitl
COPY pyproject.toml README.md ./
COPY docker ./docker
# The dependencies first (their layer outlives edits to the code): pyproject.toml's list, less
# matplotlib (the stack draws nothing; a plot asked for in the container says how to get one).
RUN python3 -m venv /opt/venv \
 && if [ -s docker/extra-ca.pem ]; then export PIP_CERT=/opt/uav-sitl/docker/extra-ca.pem; fi \
 && python3 -c "import tomllib; print('\n'.join(d for d in tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies'] if not d.startswith('matplotlib')))" > /tmp/requirements.txt \
 && /opt/venv/bin/pip install --no-cache-dir -r /tmp/requirements.txt
COPY sitl ./sitl
COPY autopilot ./autopilot
COPY gcs_tools ./gcs_tools
COPY harness ./harness
COPY analysis ./analysis
COPY uavmath ./uavmath
COPY uavlink ./uavlink
RUN if [ -s docker/extra-ca.pem ]; then export PIP_CERT=/opt/uav-sitl/docker/extra-ca.pem; fi \
 && /opt/venv/bin/pip install --no-cache-dir --no-deps . \
 && sh docker/slim.sh /opt/venv

FROM debian:bookworm-slim AS runtime

# What the base image holds and the stack never reads goes too (apt's caches: a base made by
# debootstrap keeps 84 MB of them; translations, 33 MB; manuals): the last stage copies this
# file system whole into one layer, so what is deleted here is really gone.
RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 \
 && apt-get clean \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/log/apt /var/log/dpkg.log \
           /usr/share/doc/* /usr/share/man/* /usr/share/info/* /usr/share/locale/* \
 && useradd --create-home --uid 1000 uav \
 && mkdir -p /data && chown uav /data
COPY --from=build /opt/venv /opt/venv
COPY missions /opt/uav-sitl/missions
# Compiles the physics and estimator kernels (numba) into the image, so a container starts warm:
# 30 lockstep seconds of both programs at rest, on the EKF (aligned and fusing GPS by then). As
# the user the container runs as: the cache is in its home (uavmath/jit.py's cache_dir).
USER uav
RUN /opt/venv/bin/python -c "from autopilot.estimation import estimator_for; from autopilot.params import Params; \
from harness.inprocess import simulator; from harness.lockstep import Lockstep; from autopilot.vehicle import Autopilot; \
p = Params(); Lockstep(simulator(0, (0.0, 0.0, 0.0)), Autopilot(p), estimator=estimator_for(p)).run(30.0)"

FROM scratch
COPY --from=runtime / /

USER uav
WORKDIR /opt/uav-sitl
ENV PATH=/opt/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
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
