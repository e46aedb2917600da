# fibrousx on Debian 13 with the same package list as stack/run.
#   docker build -t fibrousx .
#   docker run --rm -v "$PWD/output:/src/fibrousx/output" fibrousx            # main job
#   docker run --rm fibrousx stack/run test                                   # test suite
# stack/docker-check builds this file with podman and runs both (no registry needed).
FROM debian:trixie-slim
ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8
COPY stack/packages.txt /tmp/packages.txt
RUN apt-get update \
 && apt-get install -y --no-install-recommends $(sed -e 's/#.*//' /tmp/packages.txt) \
 && apt-get clean && rm -rf /var/lib/apt/lists/* /tmp/packages.txt
# the stack's own checks run here too (tests/test_stack.py: every listed package installed)
ENV FIBROUSX_IN_STACK=docker
WORKDIR /src/fibrousx
COPY . .
# .venv (system packages + fibrousx editable) once, at build time; stack/run
# takes its native path here (python3 imports DOLFINx >= 0.9).
RUN stack/run true
# Pre-warm: the main job once, so that its FFCx kernels (~/.cache/fenics) and
# gmsh meshes (meshes/cache) are in the image and `docker run` compiles nothing.
RUN stack/run main >/tmp/prewarm.log 2>&1 || { tail -30 /tmp/prewarm.log; exit 1; }; \
    rm -rf output /tmp/prewarm.log
CMD ["stack/run", "main"]
