# airswarm in a container: the batch host (airswarm run/paper/bench) or, with the entry point
# python -m airswarm.live, one live process (world, autopilot, router): docker/compose.yaml.
# Build from the repository root:  docker build -f docker/Dockerfile -t airswarm .
# Run a scenario:                  docker run --rm -v "$PWD/out:/out" airswarm run scenarios/open_loop_cruise.toml --out /out
FROM python:3.11-slim
WORKDIR /opt/airswarm
COPY pyproject.toml README.md ./
COPY airswarm ./airswarm
COPY autopilot ./autopilot
COPY sim_bridge ./sim_bridge
COPY swarm ./swarm
COPY gcs_scripts ./gcs_scripts
COPY bench ./bench
COPY scenarios ./scenarios
RUN pip install --no-cache-dir . \
 && python -c "import sim_bridge.world"  # compile and cache the numba kernels into the image
ENTRYPOINT ["airswarm"]
CMD ["--help"]
